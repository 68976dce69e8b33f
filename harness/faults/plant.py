"""Plant events as faults (filled in below)."""
