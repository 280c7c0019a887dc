"""The co-simulation runner: the fmpy master, runs, campaigns, SSP export, the CLI, the bench."""
