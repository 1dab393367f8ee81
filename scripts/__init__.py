"""The zswarm command: run, replay, report; the launcher."""
