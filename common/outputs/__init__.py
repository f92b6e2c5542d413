"""Outputs: the report, figures, the Rerun monitor, interface counters, progress."""
