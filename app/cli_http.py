"""The field tools' (``sarplan simulate``, ``sarplan bridge``) way of talking to the service:
send again until it answers, since reports are idempotent and robots do not give up."""

from __future__ import annotations

import threading
from collections.abc import Callable
from typing import Any

import httpx

TRANSPORT_RETRY_S = 2.0
"""The wait after the service could not be reached."""


def send_until_answered(
    client: httpx.Client,
    method: str,
    path: str,
    body: Any,
    *,
    say: Callable[[str], None],
    stop: threading.Event | None = None,
) -> httpx.Response | None:
    """The service's first answer that is not a 429 or 503: those are sent again after their
    Retry-After, and a request that could not reach the service after TRANSPORT_RETRY_S (each
    wait told through ``say``). None when ``stop`` is set first."""
    stop = stop or threading.Event()
    while not stop.is_set():
        try:
            response = client.request(method, path, json=body)
        except httpx.TransportError as exc:
            say(f"the service cannot be reached ({exc}); again in {TRANSPORT_RETRY_S:g} s")
            stop.wait(TRANSPORT_RETRY_S)
            continue
        if response.status_code in (429, 503):
            wait = float(response.headers.get("Retry-After", "2"))
            say(f"{response.status_code}, again in {wait:g} s")
            stop.wait(wait)
            continue
        return response
    return None
