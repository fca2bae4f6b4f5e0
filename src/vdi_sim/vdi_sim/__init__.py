"""Inverted pendulum on an accelerating base with the VDI sensors, and ground truth."""
