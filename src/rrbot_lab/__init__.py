"""rrbot-lab: a complete robot-control lab for the two-link RRBot."""

__version__ = "0.1.0"
