"""OpenAPI examples: the paper's 50x50 m scenarios (Sec. VI-B, Fig. 3), georeferenced, and a
mission whose robots are recalled at completion (``energy_horizon``).

``tests/api/test_http.py`` checks that they equal ``examples/`` or ``../shared/scenarios`` plus
the origin.
"""

from __future__ import annotations

from typing import Any

# An arbitrary south-west corner, so that the examples can also be fetched as GeoJSON.
EXAMPLE_ORIGIN = {"lon": 11.3426, "lat": 44.4949}


def _example(
    name: str, description: str, size_m: int, trt_s: int, profile: str, **extra: Any
) -> dict[str, Any]:
    """A square area of 10 m cells from its south-west cell, 10 robots, ERR 70 %, at 1 m/s."""
    return {
        "name": name,
        "description": description,
        "area": {"width_m": size_m, "height_m": size_m, "origin": EXAMPLE_ORIGIN},
        "cell_size_m": 10,
        "speed_mps": 1.0,
        "start": {"x_m": 5.0, "y_m": 5.0},
        "exploration_rate": 0.7,
        "target_response_time_s": trt_s,
        "fleet": {"profile": profile, "available": 10},
        **extra,
    }


def _paper_50x50(profile: str, description: str) -> dict[str, Any]:
    return _example(f"paper-50x50-{profile}", description, 50, 90, profile)


SCENARIO_EXAMPLES: dict[str, dict[str, Any]] = {
    "paper-50x50-wheeled": {
        "summary": "Paper Fig. 3a: 10 wheeled robots available (answer: 3)",
        "value": _paper_50x50(
            "wheeled",
            "Paper Sec. VI-B, Fig. 3a: 50x50 m, 10 wheeled robots available, ERR 70%, TRT 90 s, "
            "1 m/s, 10 s epochs. Paper result: 3 robots.",
        ),
    },
    "paper-50x50-quadruped": {
        "summary": "Paper Fig. 3b: 10 quadrupeds available (answer: 3)",
        "value": _paper_50x50(
            "quadruped",
            "Paper Sec. VI-B, Fig. 3b: as above with quadrupeds. Paper result: 3 robots.",
        ),
    },
    "quadrupeds-recalled-at-completion": {
        "summary": "Robots recalled once the target is met (energy_horizon: completion; answer: 1)",
        "value": _example(
            "quadrupeds-recalled-at-completion",
            "100x100 m, 10 quadrupeds available, ERR 70%, TRT 3600 s, 1 m/s, 10 s epochs, robots "
            'recalled once the target is met (energy_horizon "completion"). Under the paper\'s '
            'convention ("trt") the fixed draw to TRT, 345 kJ of 350 kJ, makes it infeasible for '
            "any fleet; recalled at completion, 1 robot explores the 70 cells in 69 epochs.",
            100,
            3600,
            "quadruped",
            energy_horizon="completion",
        ),
    },
}

PROFILE_EXAMPLE: dict[str, Any] = {
    "name": "tiny",
    "rx_w": 1.0,
    "tx_w": 1.0,
    "sensing_w": 3.0,
    "idle_w": 1.0,
    "motion_w_at_mps": [[1.0, 2.0]],
    "battery_j": 400.0,
    "max_speed_mps": 2.0,
}


REPORTS_EXAMPLES: dict[str, dict[str, Any]] = {
    "first-report": {
        "summary": "Robot 1 at the start cell, fully charged, at t0 (the examples above start there)",
        "value": {
            "reports": [
                {
                    "robot_id": 1,
                    "seq": 1,
                    "t_s": 0.0,
                    "x_m": 5.0,
                    "y_m": 5.0,
                    "battery": {"percent": 100.0},
                    "state": "exploring",
                }
            ]
        },
    },
    "with-cells-and-an-error": {
        "summary": "A report at 20 s naming the cells its sensors covered, with a warning",
        "value": {
            "reports": [
                {
                    "robot_id": 1,
                    "seq": 2,
                    "t_s": 20.0,
                    "x_m": 15.2,
                    "y_m": 4.9,
                    "battery": {"percent": 97.5},
                    "state": "exploring",
                    "explored_cells": [[1, 0], [2, 0]],
                    "errors": [{"level": "warning", "type": "wheelSlip"}],
                }
            ]
        },
    },
}
