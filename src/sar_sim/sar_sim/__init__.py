"""Simulated UAV and cellular base station (pose, SNR, sim clock), and the optional MAVLink bridge to
an ArduPilot or PX4 autopilot.
"""
