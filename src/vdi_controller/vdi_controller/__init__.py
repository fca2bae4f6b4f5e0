"""Adaptive balance controllers (torque and postural throttle) and their node."""
