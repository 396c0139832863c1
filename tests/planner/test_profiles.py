from __future__ import annotations

import pytest

from app.planner import InvalidProfileError, builtin_profiles, parse_profile


def test_builtin_profiles_match_the_paper_tables() -> None:
    p = builtin_profiles()
    w, q = p["wheeled"], p["quadruped"]
    assert (w.rx_w, w.tx_w, w.sensing_w, w.idle_w, w.battery_j, w.max_speed_mps) == (
        4.0,
        4.95,
        12.0,
        0.29,
        72000.0,
        2.0,
    )
    assert (q.rx_w, q.tx_w, q.sensing_w, q.idle_w, q.battery_j, q.max_speed_mps) == (
        15.77,
        16.72,
        76.09,
        80.33,
        350000.0,
        3.5,
    )
    assert q.sensing_components_w == {"cameras_and_nano_processors": 19.25, "lidar_3d_and_slam": 56.84}
    assert q.idle_lying_w == 21.62


@pytest.mark.parametrize(
    ("profile", "speed", "power"),
    [
        ("wheeled", 1.0, 7.40),
        ("wheeled", 0.5, 3.70),  # on the segment from (0, 0)
        ("wheeled", 2.0, 14.80),  # extrapolated along the only segment
        ("quadruped", 0.25, 26.63),
        ("quadruped", 0.5, 53.26),
        ("quadruped", 1.5, 160.04),
        ("quadruped", 3.0, 313.58),  # 211.22 + (211.22 - 108.86) * (3 - 2) / (2 - 1)
    ],
)
def test_motion_power_piecewise_linear(profile: str, speed: float, power: float) -> None:
    assert builtin_profiles()[profile].motion_w(speed) == pytest.approx(power)


def test_motion_power_above_max_speed_rejected() -> None:
    with pytest.raises(ValueError, match="outside"):
        builtin_profiles()["wheeled"].motion_w(2.5)


def test_invalid_profile_names_fields() -> None:
    with pytest.raises(InvalidProfileError) as info:
        parse_profile(
            {
                "name": "x",
                "rx_w": 0,
                "tx_w": 1,
                "sensing_w": 1,
                "idle_w": 1,
                "motion_w_at_mps": [],
                "battery_j": -1,
                "max_speed_mps": 1,
            }
        )
    fields = {i.field for i in info.value.issues}
    assert fields == {"rx_w", "motion_w_at_mps", "battery_j"}


def test_motion_point_above_max_speed_rejected() -> None:
    with pytest.raises(InvalidProfileError, match="exceeds max_speed_mps"):
        parse_profile(
            {
                "name": "x",
                "rx_w": 1,
                "tx_w": 1,
                "sensing_w": 1,
                "idle_w": 1,
                "motion_w_at_mps": [[3.0, 5.0]],
                "battery_j": 1,
                "max_speed_mps": 2,
            }
        )
