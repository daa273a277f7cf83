"""Shared bus package: Zenoh sessions, key expressions, the MAVLink 2 codec and signal table."""
