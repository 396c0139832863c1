"""A process that must not outlive its parent: a thread that ends it when the parent is gone.

Embedded planning children are started from the API process's request and reconciler threads,
so the kernel's parent-death signal (sent when the *thread* that started a child ends) would kill
them with a thread, not with the process. A thread polling the parent pid instead sees the API
process die (kill -9 included: the child is then re-parented and its parent pid changes) and
ends the child; the mission's lease then expires and a live or restarted service takes it over.
The solver process the child started from its main thread dies with it (its parent-death signal
and the end of its control connection).
"""

from __future__ import annotations

import logging
import os
import threading
import time

log = logging.getLogger(__name__)

WATCH_S = 0.5
"""How often the parent pid is looked at."""


def _watch(parent_pid: int) -> None:
    while True:
        time.sleep(WATCH_S)
        if os.getppid() != parent_pid:
            log.warning("process %s: its parent %s is gone; exiting", os.getpid(), parent_pid)
            logging.shutdown()
            os._exit(1)


def die_with_parent(parent_pid: int | None = None) -> None:
    """End this process (at once, without cleanup) within WATCH_S of the death of its parent
    (``parent_pid``, by default the current one)."""
    expected = os.getppid() if parent_pid is None else parent_pid
    if os.getppid() != expected:  # already gone
        os._exit(1)
    threading.Thread(target=_watch, args=(expected,), name="sarplan-parent-watch", daemon=True).start()
