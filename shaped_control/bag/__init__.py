"""MCAP recording, reading, replay and analysis."""
