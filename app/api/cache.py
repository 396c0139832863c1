"""What one API process keeps in memory of documents that never change: a finished mission's
status document (rendered once, then a poll costs a lookup), a plan's stored bytes, their tags.

One thread-safe least-recently-used map, :class:`LRU`, bounded by the total weight of its
values (one each, or their length in bytes); the classes below name its uses."""

from __future__ import annotations

import threading
from collections import OrderedDict
from collections.abc import Callable, Hashable
from typing import Generic, TypeVar

K = TypeVar("K", bound=Hashable)
V = TypeVar("V")

STATUS_CACHE_ENTRIES = 1024
"""Finished missions whose status document one API process keeps (about 20 kB each for a
100 x 100-cell mission with 36 trials)."""

DOCUMENT_CACHE_BYTES = 256 * 2**20
"""Bytes of stored plan documents one API process keeps in memory (about 50 missions' JSON plan
of 1.65 MB in its three codings); the rest are read from the database when asked for."""


class LRU(Generic[K, V]):
    """A thread-safe least-recently-used map whose values' total ``weight`` stays within
    ``bound``; a value heavier than the bound is not kept."""

    def __init__(self, bound: int, weight: Callable[[V], int] = lambda _: 1) -> None:
        self._bound = bound
        self._weight = weight
        self._total = 0
        self._lock = threading.Lock()
        self._values: OrderedDict[K, V] = OrderedDict()

    def get(self, key: K) -> V | None:
        with self._lock:
            value = self._values.get(key)
            if value is not None:
                self._values.move_to_end(key)
            return value

    def put(self, key: K, value: V) -> None:
        weight = self._weight(value)
        if weight > self._bound:
            return
        with self._lock:
            old = self._values.pop(key, None)
            if old is not None:
                self._total -= self._weight(old)
            self._values[key] = value
            self._total += weight
            while self._total > self._bound:
                _, dropped = self._values.popitem(last=False)
                self._total -= self._weight(dropped)


class FinishedDocuments:
    """Rendered documents by (tenant, mission id), at most ``max_entries`` of them."""

    def __init__(self, max_entries: int) -> None:
        self._documents: LRU[tuple[str, str], bytes] = LRU(max_entries)

    def get(self, tenant: str, mission_id: str) -> bytes | None:
        return self._documents.get((tenant, mission_id))

    def put(self, tenant: str, mission_id: str, document: bytes) -> None:
        self._documents.put((tenant, mission_id), document)


def bytes_lru(max_bytes: int) -> LRU[tuple[str, ...], bytes]:
    """Bytes by key, at most ``max_bytes`` of them in all."""
    return LRU(max_bytes, len)
