"""Service settings: one validated object, read from ``SARPLAN_*`` environment variables.

The planner never reads settings; the service passes it values (``settings.planner_limits``, time
limits). The planner's limits are declared once, in ``PlannerLimits``, and nested here as
``planner``; each is still its own flat variable (SARPLAN_MAX_CELLS, ...). The README lists every
setting and its default.
"""

from __future__ import annotations

from functools import cache
from pathlib import Path
from typing import Any, Literal

from pydantic import Field, field_validator, model_validator
from pydantic.fields import FieldInfo
from pydantic_settings import BaseSettings, EnvSettingsSource, PydanticBaseSettingsSource, SettingsConfigDict

from app.planner.execution.rules import ExecutionRules
from app.planner.types.limits import PlannerLimits
from app.services.hosts import HostSyntaxError, parse_patterns

DEFAULT_DATABASE_URL = "sqlite:///./sarplan.db"


class PlannerLimitsEnv(EnvSettingsSource):
    """SARPLAN_<FIELD> for each field of :class:`PlannerLimits`, into ``Settings.planner``.

    The variables stay flat (SARPLAN_MAX_CELLS, not SARPLAN_PLANNER__MAX_CELLS): one per limit,
    named as the README's settings table documents them. Matched like every other setting (the
    prefix, case-insensitive); the values are validated by PlannerLimits itself.
    """

    def __call__(self) -> dict[str, Any]:
        found = {}
        for name in PlannerLimits.model_fields:
            variable = self.env_prefix + name
            value = self.env_vars.get(variable if self.case_sensitive else variable.lower())
            if value is not None:
                found[name] = value
        return {"planner": found} if found else {}


_RULES = ExecutionRules()
"""The execution thresholds' defaults, declared once in the planner's ExecutionRules."""


class Settings(BaseSettings):
    """Every knob of the service.

    Time limits are ordered (checked below): solver_time_limit_s <= mission_time_limit_s <
    task_soft_time_limit_s < task_time_limit_s < broker_visibility_timeout_s. The mission budget
    covers the whole search (model build included) and is honoured by the planner itself; the
    Celery soft and hard limits are backstops for a process that does not come back.

    Liveness: a running mission's lease (``lease_s``) is renewed by its heartbeat every
    ``heartbeat_interval_s``; every ``reconcile_interval_s`` each reconciler gives back missions
    whose lease expired and re-sends queued missions nobody took within ``requeue_after_s``.
    """

    model_config = SettingsConfigDict(env_prefix="SARPLAN_", extra="ignore")

    database_url: str = Field(
        default=DEFAULT_DATABASE_URL,
        description="SQLAlchemy URL; PostgreSQL as postgresql+psycopg://user@host:5432/db.",
    )
    broker_url: str | None = Field(
        default=None,
        description="Celery broker (Redis) URL. Unset: embedded mode, missions run in child processes.",
    )
    task_queue: str = Field(default="sarplan", description="Celery queue the tasks go to.")
    embedded_workers: int = Field(
        default=1, ge=1, le=32, description="Planning child processes in embedded mode."
    )

    solver_time_limit_s: float = Field(
        default=120.0, gt=0, description="Largest solver.time_limit_s a scenario may ask (per trial)."
    )
    mission_time_limit_s: float = Field(
        default=1800.0,
        gt=0,
        description="Planning budget of one mission: model builds and solves of all its trials.",
    )
    task_soft_time_limit_s: float = Field(
        default=1860.0, gt=0, description="Celery soft time limit (backstop): the mission fails."
    )
    task_time_limit_s: float = Field(
        default=1920.0, gt=0, description="Celery hard time limit (backstop): the process is killed."
    )
    broker_visibility_timeout_s: float = Field(
        default=3600.0, gt=0, description="Redis redelivers an unacknowledged task after this."
    )
    max_attempts: int = Field(
        default=3, ge=1, description="Runs of one mission before it is failed for good."
    )
    lease_s: float = Field(
        default=30.0,
        gt=0,
        description="A running mission belongs to its process this long past its last heartbeat.",
    )
    heartbeat_interval_s: float = Field(
        default=10.0, gt=0, description="How often a running mission renews its lease."
    )
    reconcile_interval_s: float = Field(
        default=10.0,
        gt=0,
        description="How often each reconciler (workers, embedded process, API) looks for orphans.",
    )
    requeue_after_s: float = Field(
        default=30.0,
        gt=0,
        description="A queued mission sent this long ago and not taken by any worker is sent again.",
    )
    db_retry_s: float = Field(
        default=300.0,
        gt=0,
        description="How long a worker waits out a database outage before giving up a step.",
    )
    api_workers: int = Field(
        default=1,
        ge=1,
        le=32,
        description="API processes of `sarplan serve`, sharing its port (more than 1 needs a broker).",
    )
    worker_concurrency: int = Field(
        default=1, ge=1, le=64, description="Planning processes of one `sarplan worker`."
    )
    worker_max_tasks_per_child: int = Field(
        default=20, ge=1, description="A planning process is replaced after this many missions."
    )
    worker_max_memory_mb: int = Field(
        default=2048,
        ge=64,
        description="A planning process left above this resident memory after a mission is replaced.",
    )
    planner_nice: int = Field(
        default=0,
        ge=0,
        le=19,
        description="CPU priority (nice) of the solver and rendering processes: above 0 they give "
        "way to the API's answers, and to any other process, on a shared host.",
    )
    solver_threads: int = Field(
        default=1,
        ge=1,
        le=64,
        description="HiGHS threads of every solve; a scenario asking another solver.threads is a 422.",
    )

    planner: PlannerLimits = Field(
        default_factory=PlannerLimits,
        description=(
            "The planner's size and work limits, each read from its own flat variable "
            "SARPLAN_<FIELD> (SARPLAN_MAX_CELLS, ...; see PlannerLimits)."
        ),
    )

    auth: Literal["auto", "off"] = Field(
        default="auto",
        description=(
            "auto: API keys are required once any is active; with none the service runs open, "
            "only on a loopback address. off: open on any address (say so explicitly)."
        ),
    )
    auth_cache_s: float = Field(
        default=2.0,
        ge=0,
        description="How long an API process remembers a key's check (a revoked key is refused within it).",
    )
    header_timeout_s: float = Field(
        default=10.0,
        gt=0,
        description="Seconds a connection has to send a request's line and headers, from its start or "
        "the request's first byte (408 and closed beyond; a connection that sent nothing is closed).",
    )
    keep_alive_timeout_s: int = Field(
        default=5, ge=1, description="Seconds an idle keep-alive connection is kept after a response."
    )
    max_connections: int = Field(
        default=1024,
        ge=1,
        description="Open client connections of one API process; beyond, a new connection is answered "
        "503 and closed at once (lowered to what the open-file limit allows).",
    )
    rate_limit_per_minute: int = Field(
        default=600, ge=1, description="Requests one API key may make per minute (429 beyond)."
    )
    auth_failures_per_minute: int = Field(
        default=30,
        ge=1,
        description=(
            "Requests with a bad API key one client address may make per minute; beyond, every "
            "request of that address presenting a key is a 429 until the minute ends (no key looked up)."
        ),
    )
    tenant_max_active_missions: int = Field(
        default=20,
        ge=1,
        description=(
            "Queued plus running missions one tenant may have (429 beyond); study points do not count."
        ),
    )
    tenant_max_active_studies: int = Field(
        default=5, ge=1, description="Studies with unfinished points one tenant may have (429 beyond)."
    )
    max_body_bytes: int = Field(
        default=1_048_576, ge=1024, description="Largest request body accepted (413 beyond)."
    )
    validation_concurrency: int = Field(
        default=1,
        ge=1,
        description=(
            "Request bodies (missions, studies, replans) validated at once per API process; the "
            "others wait for a slot (503 with Retry-After after validation_wait_s)."
        ),
    )
    validation_wait_s: float = Field(
        default=30.0, gt=0, description="Longest a request waits for a validation slot (then 503)."
    )
    max_json_depth: int = Field(
        default=32, ge=4, description="Deepest nesting of arrays and objects in a request body (400 beyond)."
    )
    cors_origins: list[str] = Field(
        default_factory=list,
        description='Origins browsers may call the API from, as a JSON list (["https://desk.example"]).',
    )
    allowed_hosts: list[str] | None = Field(
        default=None,
        description=(
            'Host header values the API answers, as a JSON list (["sarplan.example", "*.ops.example", '
            '"10.0.0.5:8000"]); others get 421. Unset: while the service runs open, localhost, '
            "127.0.0.1, [::1] and the address it is bound to, with its port; any Host while keys are on."
        ),
    )
    basemap_url: str | None = Field(
        default=None,
        pattern=r"^https?://[^/?#\s]+/\S*\{z\}\S*\{x\}\S*\{y\}\S*$",
        description="Tile URL template of the dashboard's basemap (https://{s}.host/{z}/{x}/{y}.png); "
        "unset: georeferenced plans draw on a plain background.",
    )
    basemap_attribution: str = Field(
        default="", max_length=500, description="Attribution shown under the basemap (its licence's text)."
    )

    retry_after_s: int = Field(
        default=2,
        ge=1,
        description="Retry-After of every answer that cannot compute its wait: an unfinished mission "
        "or study, and every 503 (database or broker unavailable, not ready, connection limit).",
    )
    page_size: int = Field(default=20, ge=1, description="Default page size of GET /missions.")
    max_page_size: int = Field(default=100, ge=1, description="Largest ?limit= honoured.")
    execution_max_reports: int = Field(
        default=2_000_000,
        ge=1,
        description="Reports one execution may store (100 robots at 1 Hz for 5.5 hours); beyond, 409.",
    )
    execution_position_tolerance_m: float = Field(
        default=_RULES.position_tolerance_m,
        ge=0,
        description="How far outside the area a reported position may be before it is refused.",
    )
    execution_clock_skew_s: float = Field(
        default=_RULES.clock_skew_s,
        ge=0,
        description="How far before t0 or after now a report's time may be before it is refused.",
    )
    execution_silent_after_s: float = Field(
        default=_RULES.silent_after_s,
        gt=0,
        description="A robot without a report for this long raises the silent alert.",
    )
    execution_battery_margin: float = Field(
        default=_RULES.battery_margin,
        gt=0,
        le=1,
        description="A battery below the plan's by more than this share of its capacity raises battery_low.",
    )
    execution_behind_epochs: int = Field(
        default=_RULES.behind_epochs,
        ge=1,
        description="A robot more epochs than this behind its path raises the behind alert.",
    )
    stream_max_per_key: int = Field(
        default=5,
        ge=1,
        description="Open event streams one API key (or address, while open) may hold per API process.",
    )
    stream_heartbeat_s: float = Field(
        default=15.0, gt=0, description="An event stream sends a heartbeat comment when idle this long."
    )
    stream_poll_s: float = Field(
        default=1.0,
        gt=0,
        description="How often a mission's event stream looks for changes without a notification.",
    )
    stream_state_s: float = Field(
        default=5.0,
        gt=0,
        description="An execution's event stream sends the execution now at least this often.",
    )
    stream_retry_ms: int = Field(
        default=3000, ge=100, description="The reconnection delay an event stream tells its clients (retry:)."
    )
    migrations_dir: Path | None = Field(
        default=None, description="Alembic folder; default the repository's migrations/."
    )
    log_level: str = Field(default="INFO", description="Python logging level of the service.")

    @classmethod
    def settings_customise_sources(
        cls,
        settings_cls: type[BaseSettings],
        init_settings: PydanticBaseSettingsSource,
        env_settings: PydanticBaseSettingsSource,
        dotenv_settings: PydanticBaseSettingsSource,
        file_secret_settings: PydanticBaseSettingsSource,
    ) -> tuple[PydanticBaseSettingsSource, ...]:
        """The usual sources, with the planner's flat variables read after the environment's."""
        limits = PlannerLimitsEnv(settings_cls)
        return init_settings, env_settings, limits, dotenv_settings, file_secret_settings

    @model_validator(mode="before")
    @classmethod
    def _nest_planner_limits(cls, data: Any) -> Any:
        """``Settings(max_cells=30)`` means ``planner.max_cells = 30``, as SARPLAN_MAX_CELLS does."""
        if not isinstance(data, dict):
            return data
        flat = {name: data[name] for name in PlannerLimits.model_fields if name in data}
        if not flat:
            return data
        nested = data.get("planner", {})
        if isinstance(nested, PlannerLimits):
            nested = nested.model_dump()
        if not isinstance(nested, dict):
            return data  # let the validation of ``planner`` say what is wrong with it
        rest = {key: value for key, value in data.items() if key not in flat}
        return {**rest, "planner": {**nested, **flat}}

    @field_validator("allowed_hosts")
    @classmethod
    def _host_entries(cls, entries: list[str] | None) -> list[str] | None:
        """Each entry is name, name:port, *.domain or *: checked here, not at the first request."""
        if entries is not None:
            try:
                parse_patterns(entries)
            except HostSyntaxError as exc:
                raise ValueError(str(exc)) from None
        return entries

    @model_validator(mode="after")
    def _ordered_time_limits(self) -> Settings:
        problems = []
        if self.solver_time_limit_s > self.mission_time_limit_s:
            problems.append("solver_time_limit_s must not exceed mission_time_limit_s")
        if not self.mission_time_limit_s < self.task_soft_time_limit_s:
            problems.append("task_soft_time_limit_s must exceed mission_time_limit_s")
        if not self.heartbeat_interval_s * 2 <= self.lease_s:
            problems.append("lease_s must be at least twice heartbeat_interval_s")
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
        return self.planner

    @property
    def lease_grace_s(self) -> float:
        """How long a reconciler must have reached the database before it may expire leases: every
        live owner renews within this once the database is back (see app.services.reconciler)."""
        return 2 * self.heartbeat_interval_s


def setting_fields() -> dict[str, FieldInfo]:
    """Every setting by its flat name (the variable is SARPLAN_<NAME>): the fields of Settings
    and, in place of ``planner``, those of PlannerLimits."""
    own = {name: field for name, field in Settings.model_fields.items() if name != "planner"}
    return {**own, **PlannerLimits.model_fields}


@cache
def get_settings() -> Settings:
    """The process's settings, read once from the environment."""
    return Settings()
