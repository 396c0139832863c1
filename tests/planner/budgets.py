"""Scenario copies whose wall-clock budgets cannot decide a test's answer."""

from __future__ import annotations

import copy
from typing import Any

PROOF_TIME_S = 3600.0


def proving(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with the best-coverage stage and the explanation of an infeasible mission given an
    hour each (``solver.coverage_time_limit_s`` and ``explain_time_limit_s``, default 5 s): a test
    that compares them with the exhaustive oracle must get the proof, however loaded the machine
    (every case here is proven in seconds)."""
    out = copy.deepcopy(data)
    solver = out.setdefault("solver", {})
    solver["coverage_time_limit_s"] = PROOF_TIME_S
    solver["explain_time_limit_s"] = PROOF_TIME_S
    return out
