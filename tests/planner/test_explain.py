"""Explained infeasibility (issue 11): the shortest TRT, the largest ERR and the binding resource
of a mission no fleet within TFS can do, against the exhaustive oracle on tiny grids.

The oracle answers the same mission at other horizons (TRT = n epoch_s) independently of the
planner: the shortest TRT found must be feasible there, every TRT below the proven lower bound
infeasible, and "no TRT suffices" must hold at every horizon the oracle can check."""

from __future__ import annotations

import copy
from typing import Any

import pytest

from app.planner import parse_scenario, plan_mission
from tests.planner.budgets import proving
from tests.planner.oracle_fleet import most_cells_any_subfleet, solve_fleet
from tests.planner.test_curves import single
from tests.planner.test_fleet_differential import random_mixed

SEEDS = range(40)


def _cases() -> list[tuple[str, dict[str, Any]]]:
    cases = [(f"single-{s}-{k}", single(s, k)) for s in SEEDS for k in (1, 2)]
    return cases + [(f"mixed-{s}", random_mixed(s)) for s in SEEDS]


def _at(data: dict[str, Any], instants: int) -> dict[str, Any]:
    other = copy.deepcopy(data)
    other["target_response_time_s"] = instants * data["epoch_s"]
    return other


def _feasible(data: dict[str, Any], instants: int) -> bool:
    return solve_fleet(_at(data, instants)).key is not None


@pytest.mark.parametrize(("name", "data"), _cases())
def test_the_explanation_matches_the_oracle(name: str, data: dict[str, Any]) -> None:
    plan = plan_mission(parse_scenario(proving(data)))
    if plan.status != "infeasible":
        assert plan.infeasibility is None
        return
    why = plan.infeasibility
    assert why is not None, name
    epoch = data["epoch_s"]
    where = f"{name}: {plan.message}"
    n0 = plan.grid.instants
    # Largest ERR within TRT: the best-effort coverage, between what was found and its bound.
    most = most_cells_any_subfleet(data)
    free = plan.grid.free_cells
    assert why.largest_err * free == pytest.approx(plan.explored_cells, abs=1e-5 * free)
    assert why.largest_err <= most / free + 1e-6 <= why.largest_err_upper_bound + 2e-6, where
    # Shortest TRT.
    if why.shortest_trt_s is not None:
        found = round(why.shortest_trt_s / epoch)
        assert found * epoch == pytest.approx(why.shortest_trt_s)
        assert _feasible(data, found), where
        assert why.shortest_trt_completion_s == pytest.approx((found - 1) * epoch)
        assert found != n0, where
    if why.shortest_trt_lower_bound_s is not None:
        lower = round(why.shortest_trt_lower_bound_s / epoch)
        for n in range(1, lower):
            assert not _feasible(data, n), (where, n)
        if why.shortest_trt_proven:
            assert why.shortest_trt_s == why.shortest_trt_lower_bound_s, where
    if why.no_trt_suffices:
        assert why.shortest_trt_s is None and why.shortest_trt_lower_bound_s is None
        for n in range(1, 3 * n0 + 1):
            assert not _feasible(data, n), (where, n)
    # Binding resource: time proven by a plan at a longer TRT, or a single-resource bound.
    if why.binding_resource == "time" and why.binding_resource_proven and why.shortest_trt_s is not None:
        assert why.shortest_trt_s > data["target_response_time_s"] or "by TRT" in why.binding_reason
    if why.binding_resource == "energy" and why.binding_resource_proven:
        # The batteries rule out K at this horizon and at every longer one.
        for n in range(n0, 2 * n0 + 1):
            assert not _feasible(data, n), (where, n)


def test_the_cases_cover_each_kind_of_answer() -> None:
    """The seeds hold every resource, shortest TRTs above and below the TRT asked, and proven
    "no TRT suffices" (so the test above checks each)."""
    seen: set[str] = set()
    for _, data in _cases():
        plan = plan_mission(parse_scenario(proving(data)))
        why = plan.infeasibility
        if why is None:
            continue
        seen.add(why.binding_resource)
        if why.no_trt_suffices:
            seen.add("none suffices")
        if why.shortest_trt_s is not None:
            seen.add("longer" if why.shortest_trt_s > plan.target_response_time_s else "shorter")
    assert seen >= {"time", "energy", "reach", "none suffices", "longer", "shorter"}, seen
