"""Ground station: Rerun telemetry, alert console, run summary."""
