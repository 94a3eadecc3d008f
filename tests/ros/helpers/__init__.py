"""Harness for real-DDS tests: nodes under test as separate processes, a probe node here."""

from helpers.probe import Probe, wait_for
from helpers.process import NodeProcess, executable_path, start_node

__all__ = ["NodeProcess", "Probe", "executable_path", "start_node", "wait_for"]
