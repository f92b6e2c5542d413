"""Shared pieces: the numerical core, config, keys, wire schema, transports and the CLI."""
