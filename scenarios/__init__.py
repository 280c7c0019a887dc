"""Scenario files and the runner: schema, fmpy master, results, metrics, plots, CLI."""
