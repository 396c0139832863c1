"""The callback a caller passes to stop a running search (polled between trials and in HiGHS)."""

from __future__ import annotations

from collections.abc import Callable

StopCallback = Callable[[], bool]
