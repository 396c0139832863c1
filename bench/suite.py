"""The fixed benchmark suite (issue 4): open grids, 10% and 25% random obstacles (fixed seeds),
both profiles, a small-battery profile where energy binds, sizes from 5x5 up to 100x100."""

from __future__ import annotations

import json
from dataclasses import dataclass
from pathlib import Path
from typing import Any

from bench.instances import SMALL_BATTERY, grid_scenario

EXAMPLES = Path(__file__).resolve().parents[1] / "examples"


@dataclass(frozen=True)
class Case:
    name: str
    scenario: dict[str, Any]
    run_paper: bool
    """The paper formulation is run too (skipped where its model alone would not fit in memory)."""
    target: str = ""


def _paper(name: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((EXAMPLES / f"{name}.json").read_text())
    return data


def suite() -> list[Case]:
    cases = [
        Case(n, _paper(n), True, "same R and completion as paper formulation, proven, >= 50x faster")
        for n in (
            "paper-50x50-wheeled",
            "paper-50x50-quadruped",
            "paper-500x500-wheeled",
            "paper-500x500-quadruped",
        )
    ]
    cases.append(
        Case(
            "7x7-open-R3",
            grid_scenario("7x7-open-R3", 7, 7, 15, available=3),
            True,
            "proven optimal, >= 100x faster than the paper formulation",
        )
    )
    for label, frac in (("open", 0.0), ("10pct", 0.1), ("25pct", 0.25)):
        cases.append(
            Case(
                f"10x10-{label}",
                grid_scenario(f"10x10-{label}", 10, 10, 20, obstacle_fraction=frac, seed=11),
                True,
                "minimal R and completion proven within 10 s" if frac < 0.2 else "",
            )
        )
    cases.append(
        Case(
            "10x10-10pct-quadruped",
            grid_scenario(
                "10x10-10pct-quadruped", 10, 10, 20, profile="quadruped", obstacle_fraction=0.1, seed=12
            ),
            True,
        )
    )
    cases.append(
        Case(
            "8x8-small-battery",
            grid_scenario(
                "8x8-small-battery", 8, 8, 30, profile=SMALL_BATTERY, obstacle_fraction=0.1, seed=13
            ),
            True,
            "energy binds",
        )
    )
    for label, frac in (("10pct", 0.1), ("25pct", 0.25)):
        cases.append(
            Case(
                f"20x20-{label}",
                grid_scenario(f"20x20-{label}", 20, 20, 60, obstacle_fraction=frac, seed=21),
                False,
            )
        )
    for profile in ("wheeled", "quadruped"):
        cases.append(
            Case(
                f"50x50-10pct-{profile}",
                grid_scenario(
                    f"50x50-10pct-{profile}",
                    50,
                    50,
                    300,
                    profile=profile,
                    obstacle_fraction=0.1,
                    available=20,
                    seed=51,
                ),
                False,
                "minimal R proven, completion within 5% of the lower bound, < 60 s, < 4 GB",
            )
        )
    cases.append(
        Case(
            "50x50-10pct-40kJ",
            grid_scenario(
                "50x50-10pct-40kJ",
                50,
                50,
                300,
                profile={**SMALL_BATTERY, "name": "wheeled-40kJ", "battery_j": 40000.0},
                obstacle_fraction=0.1,
                available=20,
                seed=52,
            ),
            False,
            "energy binds at scale",
        )
    )
    cases.append(
        Case(
            "50x50-10pct-quadruped-err20",
            grid_scenario(
                "50x50-10pct-quadruped-err20",
                50,
                50,
                300,
                profile="quadruped",
                obstacle_fraction=0.1,
                exploration_rate=0.2,
                available=20,
                seed=53,
            ),
            False,
            "energy binds at scale",
        )
    )
    cases.append(
        Case(
            "100x100-10pct-wheeled",
            grid_scenario(
                "100x100-10pct-wheeled", 100, 100, 600, obstacle_fraction=0.1, available=40, seed=101
            ),
            False,
            "an answer with an honest bound in < 5 min",
        )
    )
    return cases
