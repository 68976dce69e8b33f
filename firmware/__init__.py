"""Software that runs on each board, written against a small HAL (no SimPy, no plant)."""
