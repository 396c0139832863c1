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
