"""A study: its SPEC, the plan of its jobs, the jobs, restoring, robustness."""
