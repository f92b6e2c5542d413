"""etc_cosim: the event-triggered, fixed-time manipulator controller of Pan et al. (2024), run as a
networked system of separate processes over Eclipse Zenoh.

The folder `common/` is this package; `plant/`, `observer/` and `controller/` are its
sub-packages `etc_cosim.plant`, `etc_cosim.observer` and `etc_cosim.controller`. Rings, imports
pointing inward: `core` (numpy only) <- `protocol` and the nodes <- `wire`, `security`,
`outputs` <- `shell` (the command line and the processes; the only ring that imports the nodes).
"""
