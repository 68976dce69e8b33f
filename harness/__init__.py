"""Everything a user drives: scenarios, runs, traces, reports and the command line."""
