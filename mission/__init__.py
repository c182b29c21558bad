"""Missions as MAVLink sees them: items, their checks and their storage."""
