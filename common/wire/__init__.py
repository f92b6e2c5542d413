"""The wire: key expressions, the msgpack schema, the ledger, endpoints, the in-memory bus,
impairments and the Zenoh transport."""
