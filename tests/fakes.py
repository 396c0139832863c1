"""Dispatchers for service tests that do not need a broker."""

from __future__ import annotations

import threading


class Recorder:
    """Remembers what it was asked to send; ``in_queue`` plays the number of sends waiting in a
    queue (its own sends never wait: they are lost, or taken at once)."""

    def __init__(self, in_queue: int | None = 0) -> None:
        self.sent: list[str] = []
        self.in_queue = in_queue
        self._lock = threading.Lock()

    def send(self, mission_id: str) -> None:
        with self._lock:
            self.sent.append(mission_id)

    def ping(self) -> None:
        pass

    def waiting(self) -> int | None:
        return self.in_queue


class Unreachable:
    """A broker that is down."""

    def send(self, mission_id: str) -> None:
        raise ConnectionError("broker down")

    def ping(self) -> None:
        raise ConnectionError("broker down")

    def waiting(self) -> int | None:
        raise ConnectionError("broker down")
