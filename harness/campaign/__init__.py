"""Fault-injection campaigns: plan (plan.py), workers (task.py, executors.py), the runner
(runner.py), results.jsonl (results.py) and the summary (report.py)."""
