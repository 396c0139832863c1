"""Dispatchers for service tests that do not need a broker."""

from __future__ import annotations

import threading


class Recorder:
    """Remembers what it was asked to send; ``held`` plays the ids waiting in a queue."""

    def __init__(self, held: set[str] | None = None) -> None:
        self.sent: list[str] = []
        self.held = held or set()
        self._lock = threading.Lock()

    def send(self, mission_id: str) -> None:
        with self._lock:
            self.sent.append(mission_id)

    def ping(self) -> None:
        pass

    def holding(self, mission_ids: list[str]) -> set[str]:
        return self.held.intersection(mission_ids)


class Unreachable:
    """A broker that is down."""

    def send(self, mission_id: str) -> None:
        raise ConnectionError("broker down")

    def ping(self) -> None:
        raise ConnectionError("broker down")

    def holding(self, mission_ids: list[str]) -> set[str]:
        raise ConnectionError("broker down")
