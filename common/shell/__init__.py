"""The application shell: command line, wiring of scenarios into nodes, the role processes,
the launcher, the reference run and batch studies. The only ring that imports the nodes."""
