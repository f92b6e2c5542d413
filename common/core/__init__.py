"""The numerical core: arm models, trajectories, the feedback laws. numpy only, no I/O."""
