"""The energy horizon: until when eq. 8 charges a robot its fixed draw (P_RX + P_idle) * epoch_s.

Instants are 0-based, t = 0..N-1; tau is the completion instant, the first t with at least K cells
explored (N - 1 when K is never reached). Robot r pays the fixed draw on the transitions
t -> t + 1 with t < h_r, its *charged transitions*, and motion and sensing on its moves:

- ``"trt"`` (the paper's eq. 8, the default): h_r = N - 1. Every robot draws to the last instant
  of TRT, after its last move too.
- ``"completion"`` (robots recalled or powered down once the target is met): h_r = tau.
- ``"last_move"`` (each robot powered down after its own last move): h_r = e_r, one more than the
  last t < tau at which r moves (0 when it never moves). A robot that waits and moves again
  pays the wait.

With ``"completion"`` and ``"last_move"`` the mission ends at tau: the plan's robots stay where
they are after tau (:func:`end_at_completion`), their batteries stay constant, and the explored
area stays at its value at tau.

The three are ordered: a plan of ``"trt"`` is a plan of ``"completion"`` (cut at tau, it pays
less), and one of ``"completion"`` is one of ``"last_move"`` (e_r <= tau). So the fewest robots
and the earliest completion can only fall from one mode to the next: a plan that keeps the
batteries under ``"trt"`` is a plan under all three, and a bound proved for ``"last_move"``
holds for all three.
"""

from __future__ import annotations

from collections.abc import Sequence

from app.planner.types.scenario import EnergyHorizon

__all__ = [
    "EnergyHorizon",
    "charged_transitions",
    "completion_instant",
    "end_at_completion",
    "ends_at_completion",
]


def ends_at_completion(horizon: EnergyHorizon) -> bool:
    """Whether the mission (and its plan) ends at the completion instant."""
    return horizon != "trt"


def completion_instant(explored_by_instant: Sequence[int], required: int) -> int:
    """tau: the first 0-based instant with ``required`` cells explored (N - 1 when never)."""
    for t, count in enumerate(explored_by_instant):
        if count >= required:
            return t
    return len(explored_by_instant) - 1


def end_at_completion(paths: list[list[int]], tau: int) -> list[list[int]]:
    """The paths with every robot staying at its cell of instant ``tau`` after it."""
    return [path[: tau + 1] + [path[tau]] * (len(path) - tau - 1) for path in paths]


def charged_transitions(horizon: EnergyHorizon, paths: Sequence[Sequence[int]], tau: int) -> list[int]:
    """h_r of every robot (module docstring) for ``paths`` of N instants ending at ``tau``."""
    if not paths:
        return []
    if horizon == "trt":
        return [len(paths[0]) - 1] * len(paths)
    if horizon == "completion":
        return [tau] * len(paths)
    return [next((t + 1 for t in range(tau - 1, -1, -1) if path[t + 1] != path[t]), 0) for path in paths]
