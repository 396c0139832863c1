"""Robot energy profiles (paper Sec. V, Tables I and II).

Powers are in watts. The paper's eq. 8 subtracts powers once per epoch; sarplan multiplies every
power by the epoch length ``epoch_s`` to get joules (see :mod:`app.planner.compile.energy`).
"""

from __future__ import annotations

import itertools
import json
from functools import cache
from importlib import resources
from typing import Annotated

from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from app.planner.types.errors import FieldIssue, InvalidProfileError

_NAME_PATTERN = r"^[A-Za-z0-9][A-Za-z0-9_.-]{0,63}$"

_Speed = Annotated[float, Field(strict=True, gt=0, description="Speed [m/s].")]
_Power = Annotated[float, Field(strict=True, gt=0, description="Power [W].")]


class EnergyProfile(BaseModel):
    """The energy profile of one robot type; units are in the field names.

    Every number must be finite (``Infinity`` and ``NaN``, which Python's json reads, are
    refused). The JSON schema states every rule the validator enforces except two it cannot
    express: motion points have distinct speeds, and none is above ``max_speed_mps``.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    name: str = Field(pattern=_NAME_PATTERN, description="Profile name, e.g. 'wheeled'.")
    description: str | None = Field(default=None, max_length=2000)
    rx_w: float = Field(strict=True, gt=0, description="Cellular reception power P_RX [W], always drawn.")
    tx_w: float = Field(
        strict=True, gt=0, description="Cellular transmission power P_TX [W] at the reference distance."
    )
    sensing_w: float = Field(
        strict=True, gt=0, description="Sensing power P_SEN [W] (cameras, LiDAR, processing)."
    )
    idle_w: float = Field(strict=True, gt=0, description="Idle power [W], always drawn.")
    motion_w_at_mps: list[tuple[_Speed, _Power]] = Field(
        min_length=1,
        description=(
            "Measured motion power: [speed m/s, power W] points, speeds distinct and at most max_speed_mps."
        ),
    )
    battery_j: float = Field(strict=True, gt=0, description="Battery capacity B_max [J].")
    max_speed_mps: float = Field(strict=True, gt=0, description="Maximum speed [m/s].")
    sensing_components_w: dict[str, Annotated[float, Field(strict=True)]] | None = Field(
        default=None, description="Optional breakdown of sensing_w [W] (informative)."
    )
    optional_components_w: dict[str, Annotated[float, Field(strict=True)]] | None = Field(
        default=None, description="Optional extra components not included in sensing_w [W]."
    )
    idle_lying_w: float | None = Field(
        strict=True, default=None, ge=0, description="Idle power lying down [W]."
    )

    @field_validator("motion_w_at_mps")
    @classmethod
    def _motion_points(cls, points: list[tuple[float, float]]) -> list[tuple[float, float]]:
        speeds = [s for s, _ in points]
        if len(set(speeds)) != len(speeds):
            raise ValueError("motion points must have distinct speeds")
        return sorted(points)

    @model_validator(mode="after")
    def _speeds_within_max(self) -> EnergyProfile:
        fastest = max(s for s, _ in self.motion_w_at_mps)
        if fastest > self.max_speed_mps:
            raise ValueError(f"a motion point at {fastest} m/s exceeds max_speed_mps {self.max_speed_mps}")
        return self

    def motion_w(self, speed_mps: float) -> float:
        """Motion power [W] at ``speed_mps``.

        Piecewise linear through (0, 0) and the measured points, extrapolated along the last
        segment up to ``max_speed_mps``.
        """
        if speed_mps < 0 or speed_mps > self.max_speed_mps:
            raise ValueError(f"speed {speed_mps} m/s outside [0, {self.max_speed_mps}]")
        points = [(0.0, 0.0), *self.motion_w_at_mps]
        for (s0, p0), (s1, p1) in itertools.pairwise(points):
            if speed_mps <= s1:
                return p0 + (p1 - p0) * (speed_mps - s0) / (s1 - s0)
        (s0, p0), (s1, p1) = points[-2], points[-1]
        return p1 + (p1 - p0) * (speed_mps - s1) / (s1 - s0)


def parse_profile(data: object, loc: tuple[str | int, ...] = ()) -> EnergyProfile:
    """Validate a profile document, raising :class:`InvalidProfileError` with field paths."""
    try:
        return EnergyProfile.model_validate(data)
    except ValidationError as exc:
        raise InvalidProfileError(
            [FieldIssue((*loc, *err["loc"]), err["msg"]) for err in exc.errors()]
        ) from None


@cache
def builtin_profiles() -> dict[str, EnergyProfile]:
    """The paper's two profiles, keyed by name (read-only data shipped with the package)."""
    raw = json.loads(resources.files("app.planner.types").joinpath("data/profiles.json").read_text())
    profiles = [EnergyProfile.model_validate(item) for item in raw]
    return {p.name: p for p in profiles}
