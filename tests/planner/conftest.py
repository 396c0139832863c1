from __future__ import annotations

import copy
import json
from pathlib import Path
from typing import Any

import pytest

EXAMPLES = Path(__file__).resolve().parents[2] / "examples"


def load_example(name: str) -> dict[str, Any]:
    data: dict[str, Any] = json.loads((EXAMPLES / f"{name}.json").read_text())
    return data


@pytest.fixture
def base_scenario() -> dict[str, Any]:
    """A small valid scenario to mutate in validation tests."""
    return copy.deepcopy(
        {
            "name": "small",
            "area": {"width_m": 30, "height_m": 30},
            "cell_size_m": 10,
            "speed_mps": 1.0,
            "epoch_s": 10,
            "start": {"x_m": 5, "y_m": 5},
            "exploration_rate": 0.5,
            "target_response_time_s": 40,
            "fleet": {"profile": "wheeled", "available": 2},
        }
    )
