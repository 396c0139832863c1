"""Which ``Host`` a request may name: the allow-list of ``SARPLAN_ALLOWED_HOSTS`` and the
loopback names an open service answers by default (the defence against DNS rebinding).

A page on ``evil.example`` that rebinds its name to 127.0.0.1 is same-origin for the browser
with the service on loopback, but its requests still carry ``Host: evil.example:PORT``: the
name is what tells them apart from the local user's.

An entry is ``name`` or ``name:port``. ``name`` is a DNS name, an IPv4 address or a bracketed
IPv6 address (``[::1]``), compared case-insensitively and without a trailing dot. An entry
without a port admits its name on every port; with one, only that port (a ``Host`` without a
port has the default port of the request's scheme, 80 for http, 443 for https). ``*.example.org``
admits every name below ``example.org`` (not ``example.org`` itself), and ``*`` alone admits
every ``Host`` (for a proxy in front that checks it). Pure: no web framework, no database.
"""

from __future__ import annotations

import contextlib
import functools
import ipaddress
import re
from collections.abc import Iterable
from dataclasses import dataclass

# A registered name (RFC 3986 sec. 3.2.2, restricted to what DNS and /etc/hosts names use) or an
# IPv4 address, and an IPv6 literal in brackets.
_NAME = re.compile(r"^[a-z0-9_]([a-z0-9_-]*[a-z0-9_])?(\.[a-z0-9_]([a-z0-9_-]*[a-z0-9_])?)*$")
_IPV6_LITERAL = re.compile(r"^\[([0-9a-f:.]+)\]$")
DEFAULT_PORTS = {"http": 80, "https": 443, "ws": 80, "wss": 443}
LOOPBACK_NAMES = ("localhost", "127.0.0.1", "[::1]")
WILDCARD_BINDS = frozenset({"0.0.0.0", "::", "[::]", ""})
"""Addresses that bind every interface: they are no name a client would send."""


class HostSyntaxError(ValueError):
    """A ``Host`` value or an allow-list entry that is not ``name`` or ``name:port``."""


@dataclass(frozen=True)
class HostName:
    """A parsed ``Host``: its normalised name and its port (None when the header gave none)."""

    name: str
    port: int | None


def _name(raw: str) -> str:
    name = raw.lower()
    literal = _IPV6_LITERAL.match(name)
    if literal is not None:
        try:
            return f"[{ipaddress.IPv6Address(literal.group(1)).compressed}]"
        except ValueError:
            raise HostSyntaxError(f"{raw!r} is not an IPv6 address") from None
    name = name.removesuffix(".")
    if not _NAME.match(name) or len(name) > 253:
        raise HostSyntaxError(f"{raw!r} is not a host name or address")
    return name


def parse_host(value: str) -> HostName:
    """``name[:port]`` as a Host header (RFC 9110 sec. 7.2) or an allow-list entry carries it."""
    value = value.strip()
    if value.startswith("["):
        close = value.find("]")
        name, rest = value[: close + 1], value[close + 1 :]
        if close < 0 or (rest and not rest.startswith(":")):
            raise HostSyntaxError(f"{value!r} is not [IPv6 address] or [IPv6 address]:port")
        port_text = rest[1:] if rest else None
    else:
        name, sep, port_text_or_empty = value.partition(":")
        port_text = port_text_or_empty if sep else None
    if not name:
        raise HostSyntaxError(f"{value!r} names no host")
    port: int | None = None
    if port_text:  # "name:" has the default port (RFC 3986 sec. 3.2.3)
        if not port_text.isdigit() or len(port_text) > 5 or not 0 < int(port_text) <= 65535:
            raise HostSyntaxError(f"{value!r}: the port must be a number from 1 to 65535")
        port = int(port_text)
    return HostName(_name(name), port)


@dataclass(frozen=True)
class HostPattern:
    """One allow-list entry."""

    name: str
    """The name, or the parent domain of a ``*.`` entry; empty for ``*``."""
    port: int | None
    below: bool = False
    """A ``*.`` entry: names below ``name`` match, ``name`` itself does not."""

    @classmethod
    def parse(cls, entry: str) -> HostPattern:
        entry = entry.strip()
        if entry == "*":
            return cls("", None, below=True)
        if entry.startswith("*."):
            parent = parse_host(entry[2:])
            if parent.name.startswith("["):
                raise HostSyntaxError(f"{entry!r}: '*.' stands before a domain name, not an address")
            return cls(parent.name, parent.port, below=True)
        if "*" in entry:
            raise HostSyntaxError(f"{entry!r}: a wildcard is '*' alone or a leading '*.'")
        host = parse_host(entry)
        return cls(host.name, host.port)

    def admits(self, host: HostName, default_port: int | None) -> bool:
        if self.below:
            if self.name and not host.name.endswith("." + self.name):
                return False
        elif host.name != self.name:
            return False
        return self.port is None or self.port == (host.port if host.port is not None else default_port)

    def __str__(self) -> str:
        name = ("*." + self.name if self.name else "*") if self.below else self.name
        return name if self.port is None else f"{name}:{self.port}"


def parse_patterns(entries: Iterable[str]) -> tuple[HostPattern, ...]:
    """Every entry parsed; HostSyntaxError naming the first that is not one."""
    return tuple(HostPattern.parse(entry) for entry in entries)


@functools.cache
def loopback_patterns(port: int, bind_host: str | None = None) -> tuple[HostPattern, ...]:
    """What an open service admits by default: its loopback names with its port and, when it
    is bound to one particular address or name (not every interface), that one too. Asked on
    every request of an open service, made once per (port, address)."""
    names = list(LOOPBACK_NAMES)
    if bind_host is not None and bind_host.strip() not in WILDCARD_BINDS:
        bound = bind_host.strip()
        if ":" in bound and not bound.startswith("["):
            bound = f"[{bound}]"  # an IPv6 address as --host takes it
        with contextlib.suppress(HostSyntaxError):  # not a name a client can send: nothing to add
            names.append(parse_host(bound).name)
    return tuple(dict.fromkeys(HostPattern(_name(name), port) for name in names))


def admitted(host: HostName, patterns: Iterable[HostPattern], default_port: int | None) -> bool:
    return any(pattern.admits(host, default_port) for pattern in patterns)
