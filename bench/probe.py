"""What the exact-method probes of issue 20 (``bench.cg_bound``, ``bench.window_resolve``,
``bench.tail_resolve``) share: a frontier case by name, the planner's plan of it replayed, a
quiet HiGHS instance and its rows, and the Markdown table each writes to ``bench/results``."""

from __future__ import annotations

import time
from dataclasses import dataclass, field
from pathlib import Path

import highspy
import numpy as np

from app.planner.compile.instance import Instance, build_instance
from app.planner.compile.solution import Solution
from app.planner.fleet.search import plan_mission
from app.planner.types.limits import PlannerLimits
from app.planner.types.plan import Plan
from app.planner.types.scenario import Scenario, parse_scenario
from bench.frontier_cases import Case, cases

RESULTS = Path(__file__).resolve().parent / "results"
INF = highspy.kHighsInf


@dataclass(frozen=True)
class Probed:
    case: Case
    scenario: Scenario
    instance: Instance


def frontier_case(prefix: str, limits: PlannerLimits) -> Probed:
    """The frontier case whose name starts with ``prefix``, parsed and compiled."""
    case = next(c for c in cases() if c.name.startswith(prefix))
    scenario = parse_scenario(case.scenario, limits)
    return Probed(case, scenario, build_instance(scenario, limits=limits))


def planned(probed: Probed, limits: PlannerLimits, budget_s: float) -> tuple[Plan, Solution]:
    """The planner's plan within ``budget_s``, and its paths replayed as a :class:`Solution`."""
    instance = probed.instance
    plan = plan_mission(probed.scenario, limits=limits, deadline=time.monotonic() + budget_s)
    team = instance.robots((len(plan.robots),))
    paths = [[instance.grid.index[(p.col, p.row)] for p in robot.path] for robot in plan.robots]
    return plan, Solution.replayed(instance, paths, team)


def quiet_highs() -> highspy.Highs:
    h = highspy.Highs()  # type: ignore[no-untyped-call]
    h.setOptionValue("output_flag", False)
    return h


def add_row(h: highspy.Highs, low: float, high: float, idx: list[int], val: list[float]) -> None:
    h.addRow(low, high, len(idx), np.array(idx, dtype=np.int32), np.array(val, dtype=np.float64))


@dataclass
class Report:
    """A Markdown table, each row printed as it comes and the whole written by :meth:`write`."""

    title: str
    intro: str
    columns: list[str]
    lines: list[str] = field(default_factory=list)

    def __post_init__(self) -> None:
        stamp = time.strftime("%Y-%m-%d %H:%M")
        self.lines = [f"# {self.title}", "", f"{self.intro} ({stamp}, 2 cores.)", ""]
        self.lines += ["| " + " | ".join(self.columns) + " |", "|" + "---|" * len(self.columns)]

    def row(self, *cells: object) -> None:
        line = "| " + " | ".join(str(c) for c in cells) + " |"
        print(line, flush=True)
        self.lines.append(line)

    def write(self, name: str) -> None:
        RESULTS.mkdir(exist_ok=True)
        (RESULTS / name).write_text("\n".join(self.lines) + "\n")
