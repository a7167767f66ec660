"""Rowpilot: navigation system of an autonomous weeding robot (Bakker et al. 2011)."""

__version__ = "0.1.0"
