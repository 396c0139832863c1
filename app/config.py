"""Service settings: one validated object, read from ``SARPLAN_*`` environment variables.

The planner never reads settings; the service turns them into values (``PlannerLimits``, time
limits) and passes those in. See ``docs/service.md`` for every setting and its default.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path

from pydantic import Field, model_validator
from pydantic_settings import BaseSettings, SettingsConfigDict

from app.planner.limits import PlannerLimits

DEFAULT_DATABASE_URL = "sqlite:///./sarplan.db"


class Settings(BaseSettings):
    """Every knob of the service. Time limits are ordered (checked below):

    solver_time_limit_s <= mission_time_limit_s,
    mission_time_limit_s + solver_time_limit_s < task_soft_time_limit_s
    < task_time_limit_s < broker_visibility_timeout_s.

    The mission budget is checked between trials, so a trial that starts just before the budget
    runs out may last one more solver limit; the soft limit leaves room for it. The hard limit
    kills a stuck process, and the broker redelivers an unacknowledged message only after the
    visibility timeout, i.e. never while its task may still be running.
    """

    model_config = SettingsConfigDict(env_prefix="SARPLAN_", extra="ignore")

    database_url: str = Field(
        default=DEFAULT_DATABASE_URL,
        description="SQLAlchemy URL; PostgreSQL as postgresql+psycopg://user@host:5432/db.",
    )
    broker_url: str | None = Field(
        default=None,
        description="Celery broker (Redis) URL. Unset: embedded mode, missions run in-process.",
    )
    task_queue: str = Field(default="sarplan", description="Celery queue the tasks go to.")
    embedded_workers: int = Field(default=1, ge=1, le=32, description="Planning threads in embedded mode.")

    solver_time_limit_s: float = Field(
        default=120.0, gt=0, description="Largest solver.time_limit_s a scenario may ask (per trial)."
    )
    mission_time_limit_s: float = Field(
        default=1800.0, gt=0, description="Planning budget of one mission (all its trials)."
    )
    task_soft_time_limit_s: float = Field(
        default=2100.0, gt=0, description="Celery soft time limit: the task fails the mission."
    )
    task_time_limit_s: float = Field(
        default=2400.0, gt=0, description="Celery hard time limit: the process is killed."
    )
    broker_visibility_timeout_s: float = Field(
        default=3600.0, gt=0, description="Redis redelivers an unacknowledged task after this."
    )
    max_attempts: int = Field(
        default=3, ge=1, description="Runs of one mission before it is failed for good."
    )
    recovery_interval_s: float = Field(
        default=60.0, gt=0, description="How often the API re-sends missions nobody is running."
    )

    max_cells: int = Field(
        default=PlannerLimits.max_cells, ge=1, description="Most free grid cells of a scenario."
    )
    max_instants: int = Field(
        default=PlannerLimits.max_instants, ge=1, description="Most instants N = floor(TRT/epoch)."
    )
    max_fleet_size: int = Field(
        default=PlannerLimits.max_fleet_size, ge=1, description="Largest fleet.available (TFS)."
    )
    max_model_binaries: int = Field(
        default=PlannerLimits.max_model_binaries,
        ge=1,
        description="Largest MILP (binary variables of one trial) the 'paper' formulation builds.",
    )
    max_exact_binaries: int = Field(
        default=PlannerLimits.max_exact_binaries,
        ge=0,
        description="Largest exact model the 'default' formulation builds to close a gap.",
    )
    construct_time_s: float = Field(
        default=PlannerLimits.construct_time_s,
        gt=0,
        description="Time budget of the constructive plan for one fleet size.",
    )

    retry_after_s: int = Field(default=2, ge=1, description="Retry-After sent while a mission is unfinished.")
    page_size: int = Field(default=20, ge=1, description="Default page size of GET /missions.")
    max_page_size: int = Field(default=100, ge=1, description="Largest ?limit= honoured.")
    migrations_dir: Path | None = Field(
        default=None, description="Alembic folder; default the repository's migrations/."
    )
    log_level: str = Field(default="INFO", description="Python logging level of the service.")

    @model_validator(mode="after")
    def _ordered_time_limits(self) -> Settings:
        problems = []
        if self.solver_time_limit_s > self.mission_time_limit_s:
            problems.append("solver_time_limit_s must not exceed mission_time_limit_s")
        budget = self.mission_time_limit_s + self.solver_time_limit_s
        if not budget < self.task_soft_time_limit_s:
            problems.append(
                "task_soft_time_limit_s must exceed mission_time_limit_s + solver_time_limit_s "
                f"({budget:g} s)"
            )
        if not self.task_soft_time_limit_s < self.task_time_limit_s:
            problems.append("task_time_limit_s must exceed task_soft_time_limit_s")
        if not self.task_time_limit_s < self.broker_visibility_timeout_s:
            problems.append("broker_visibility_timeout_s must exceed task_time_limit_s")
        if self.page_size > self.max_page_size:
            problems.append("page_size must not exceed max_page_size")
        if problems:
            raise ValueError("; ".join(problems))
        return self

    @property
    def embedded(self) -> bool:
        """No broker: missions run in a worker pool inside the API process."""
        return not self.broker_url

    @property
    def planner_limits(self) -> PlannerLimits:
        return PlannerLimits(
            max_cells=self.max_cells,
            max_instants=self.max_instants,
            max_fleet_size=self.max_fleet_size,
            max_model_binaries=self.max_model_binaries,
            max_exact_binaries=self.max_exact_binaries,
            construct_time_s=self.construct_time_s,
        )

    @property
    def lease_s(self) -> float:
        """How long a claimed mission belongs to its worker: past the hard time limit the task
        is surely dead, so the mission may be run again."""
        return self.task_time_limit_s + 60.0


@cache
def get_settings() -> Settings:
    """The process's settings, read once from the environment."""
    return Settings()
