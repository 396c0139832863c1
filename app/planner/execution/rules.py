"""The thresholds of execution tracking: how far off the area a position may be, when a robot
counts as silent, and when an alert is raised. The service fills them from its settings."""

from __future__ import annotations

from dataclasses import dataclass


@dataclass(frozen=True)
class ExecutionRules:
    position_tolerance_m: float = 20.0
    """A reported position farther than this from the area is refused (localisation error makes
    a few metres outside common; those are tracked at the nearest free cell)."""
    clock_skew_s: float = 5.0
    """A report may be timed this much before the deployment (read as the deployment) or after
    now (kept as it is) before it is refused."""
    silent_after_s: float = 30.0
    """A robot with no report for this long raises the "silent" alert."""
    battery_margin: float = 0.10
    """A battery below the plan's prediction by more than this share of its capacity raises
    the "battery_low" alert."""
    behind_epochs: int = 5
    """A robot more than this many epochs behind its path raises the "behind" alert."""
