"""Simulation side: world and landing pad, downward camera, rangefinder, built-in vehicle."""
