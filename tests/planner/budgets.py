"""Scenario copies whose wall-clock budgets cannot decide a test's answer."""

from __future__ import annotations

import copy
from typing import Any

PROOF_TIME_S = 3600.0


def proving(data: dict[str, Any]) -> dict[str, Any]:
    """``data`` with the best-coverage stage of an infeasible mission given an hour
    (``solver.coverage_time_limit_s``, default 5 s): a test that compares that coverage with the
    exhaustive oracle must get the proof, however loaded the machine (every case here is proven
    in seconds)."""
    out = copy.deepcopy(data)
    out.setdefault("solver", {})["coverage_time_limit_s"] = PROOF_TIME_S
    return out
