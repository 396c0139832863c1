"""Rendered documents of finished missions, kept in memory: a finished mission never changes,
so its status document is rendered once and then served as bytes (a poll then costs a lookup)."""

from __future__ import annotations

import threading
from collections import OrderedDict

STATUS_CACHE_ENTRIES = 1024
"""Finished missions whose status document one API process keeps (about 20 kB each for a
100 x 100-cell mission with 36 trials)."""


class FinishedDocuments:
    """A thread-safe least-recently-used map from (tenant, mission id) to a rendered document."""

    def __init__(self, max_entries: int) -> None:
        self._max = max_entries
        self._lock = threading.Lock()
        self._documents: OrderedDict[tuple[str, str], bytes] = OrderedDict()

    def get(self, tenant: str, mission_id: str) -> bytes | None:
        with self._lock:
            document = self._documents.get((tenant, mission_id))
            if document is not None:
                self._documents.move_to_end((tenant, mission_id))
            return document

    def put(self, tenant: str, mission_id: str, document: bytes) -> None:
        with self._lock:
            self._documents[(tenant, mission_id)] = document
            self._documents.move_to_end((tenant, mission_id))
            while len(self._documents) > self._max:
                self._documents.popitem(last=False)


DOCUMENT_CACHE_BYTES = 256 * 2**20
"""Bytes of stored plan documents one API process keeps in memory (about 50 missions' JSON plan
of 1.65 MB in its three codings); the rest are read from the database when asked for."""


class BytesLRU:
    """A thread-safe least-recently-used map bounded by the total length of its values; a value
    longer than the bound is not kept."""

    def __init__(self, max_bytes: int) -> None:
        self._max = max_bytes
        self._size = 0
        self._lock = threading.Lock()
        self._values: OrderedDict[tuple[str, ...], bytes] = OrderedDict()

    def get(self, key: tuple[str, ...]) -> bytes | None:
        with self._lock:
            value = self._values.get(key)
            if value is not None:
                self._values.move_to_end(key)
            return value

    def put(self, key: tuple[str, ...], value: bytes) -> None:
        if len(value) > self._max:
            return
        with self._lock:
            old = self._values.pop(key, None)
            if old is not None:
                self._size -= len(old)
            self._values[key] = value
            self._size += len(value)
            while self._size > self._max:
                _, dropped = self._values.popitem(last=False)
                self._size -= len(dropped)

    @property
    def size_bytes(self) -> int:
        return self._size
