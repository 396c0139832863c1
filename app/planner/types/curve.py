"""A coverage curve: the most cells a fleet of a given size explores by each instant (the curves
of the paper's Figs. 3 and 4), with the plan that explores them and a proven bound."""

from __future__ import annotations

from pydantic import BaseModel, ConfigDict, Field

from app.planner.types.paths import RobotPlan


class _Value(BaseModel):
    model_config = ConfigDict(extra="forbid", frozen=True)


class CurvePoint(_Value):
    instant: int = Field(description="1-based instant index.")
    time_s: float
    explored_cells: int = Field(description="Cells the plan found has explored by this instant.")
    explored_fraction: float
    upper_bound_cells: int = Field(
        description="Proven upper bound on the cells any plan of this fleet explores by this instant."
    )
    upper_bound_fraction: float


class CoverageCurve(_Value):
    """Explored cells by instant for ``fleet_size`` robots of one profile, whatever ERR and TFS say.

    At each instant ``explored_cells`` is the most of the plans found (the coverage stage's plan,
    with the most cells by the last instant, and the constructive plan, which explores as early as
    it can); ``robots`` are the coverage stage's plan. The bound is valid at each instant
    separately, so the most cells by an instant lie between the two; ``proven`` when they meet at
    every instant."""

    fleet_size: int
    profile: str
    proven: bool = Field(description="explored_cells == upper_bound_cells at every instant.")
    points: list[CurvePoint]
    robots: list[RobotPlan] = Field(
        description="The paths of the plan with the most cells by the last instant."
    )
    message: str
    time_limit_reached: bool = Field(
        default=False, description="The search's deadline (not the coverage time limit) stopped it."
    )
    wall_time_s: float
