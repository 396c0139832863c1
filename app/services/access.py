"""Who may reach the service: open or keyed, the start-up rule, the per-key rate limiter and
the limit of failed authentications per address."""

from __future__ import annotations

import ipaddress
from enum import StrEnum

from sqlalchemy.engine import Engine

from app.config import Settings
from app.planner.types.errors import SarplanError
from app.services.auth_failures import FailedAuthentications
from app.services.keys import keys_active
from app.services.ratelimit import Counter, MemoryCounter, RateLimiter, RedisCounter


class AccessMode(StrEnum):
    keys = "keys"
    """Every request needs an active API key."""
    open_loopback = "open-loopback"
    """No key is active and the service is bound to a loopback address: requests need no key."""
    open_auth_off = "open-auth-off"
    """No key is active and SARPLAN_AUTH=off: requests need no key, from any address."""
    closed = "closed"
    """No key is active, the service is reachable from other machines and auth is not off:
    every request is refused until a key is created."""


DESCRIPTIONS = {
    AccessMode.keys: "API keys required (Authorization: Bearer <key>)",
    AccessMode.open_loopback: "open: no API key is active; reachable from this machine only (loopback)",
    AccessMode.open_auth_off: "open: no API key is active and SARPLAN_AUTH=off; anyone who can reach the "
    "port can use the service",
    AccessMode.closed: "closed: no API key is active; create one with 'sarplan keys create'",
}


class StartupRefused(SarplanError):
    title = "Refusing to start"


def is_loopback(host: str) -> bool:
    """Whether ``host`` (an address or name to bind) is reachable only from this machine."""
    if host == "localhost":
        return True
    try:
        return ipaddress.ip_address(host.strip("[]")).is_loopback
    except ValueError:
        return False


def open_allowed(settings: Settings, host: str) -> bool:
    return settings.auth == "off" or is_loopback(host)


def access_mode(engine: Engine, allowed_open: bool, settings: Settings | None = None) -> AccessMode:
    if keys_active(engine):
        return AccessMode.keys
    if not allowed_open:
        return AccessMode.closed
    if settings is not None and settings.auth == "off":
        return AccessMode.open_auth_off
    return AccessMode.open_loopback


def check_startup(engine: Engine, settings: Settings, host: str) -> AccessMode:
    """The access mode of a service about to bind ``host``; StartupRefused when it would have to
    run open on an address other machines reach without SARPLAN_AUTH=off."""
    mode = access_mode(engine, open_allowed(settings, host), settings)
    if mode is AccessMode.closed:
        raise StartupRefused(
            f"no API key is active and {host!r} is not a loopback address, so the service would be "
            "open to anyone who can reach it. Create a key first ('sarplan keys create --tenant NAME "
            "--role admin'), bind 127.0.0.1, or set SARPLAN_AUTH=off to run open on purpose."
        )
    return mode


def _counter(settings: Settings) -> Counter:
    """Counts in Redis when the service has a broker (shared by every API process), else in
    this process."""
    if settings.broker_url:
        return RedisCounter(settings.broker_url, settings.task_queue)
    return MemoryCounter()


def rate_limiter(settings: Settings) -> RateLimiter:
    """Requests per key (per client address while open) and minute."""
    return RateLimiter(_counter(settings), settings.rate_limit_per_minute)


def failed_authentications(settings: Settings) -> FailedAuthentications:
    """Failed authentications per client address and minute."""
    return FailedAuthentications(RateLimiter(_counter(settings), settings.auth_failures_per_minute))
