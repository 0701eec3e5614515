"""Simulated devices: twins of the hardware boxes that tests and the demo drive by script."""
