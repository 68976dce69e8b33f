"""Timing-jitter studies: sweep timing parameters over a scenario, several seeds per point,
through the campaign runner; per-point metrics, results files and figures."""
