"""GRBL 1.1 protocol: message parsing, code tables, real-time bytes."""
