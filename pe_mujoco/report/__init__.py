"""A study's report: its data, statistics, tables, figures and markdown."""
