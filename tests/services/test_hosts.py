"""The Host allow-list: parsing of Host values and entries, and what each entry admits."""

from __future__ import annotations

import pytest
from pydantic import ValidationError

from app.config import Settings
from app.services.hosts import (
    HostName,
    HostPattern,
    HostSyntaxError,
    admitted,
    loopback_patterns,
    parse_host,
)


@pytest.mark.parametrize(
    ("value", "expected"),
    [
        ("localhost:8000", HostName("localhost", 8000)),
        ("LocalHost.:8000", HostName("localhost", 8000)),  # case and the root's trailing dot
        ("127.0.0.1", HostName("127.0.0.1", None)),
        ("[::1]:8000", HostName("[::1]", 8000)),
        ("[0:0:0:0:0:0:0:1]", HostName("[::1]", None)),  # one spelling of each IPv6 address
        ("desk.example:", HostName("desk.example", None)),  # an empty port is the default
    ],
)
def test_host_values_are_parsed_and_normalised(value: str, expected: HostName) -> None:
    assert parse_host(value) == expected


@pytest.mark.parametrize(
    "value",
    ["", ":8000", "::1", "[::1", "[::1]8000", "[zz::1]", "a b", "evil.example:99999", "evil.example:8o",
     "user@evil.example", "evil.example/path", "-x.example", "a..b"],
)  # fmt: skip
def test_malformed_host_values_are_refused(value: str) -> None:
    with pytest.raises(HostSyntaxError):
        parse_host(value)


def _admits(entry: str, host: str, default_port: int = 80) -> bool:
    return admitted(parse_host(host), [HostPattern.parse(entry)], default_port)


def test_an_entry_without_a_port_admits_its_name_on_every_port() -> None:
    assert _admits("desk.example", "desk.example")
    assert _admits("desk.example", "DESK.example:8443")
    assert not _admits("desk.example", "desk.example.evil.example")
    assert not _admits("desk.example", "evil.example")


def test_an_entry_with_a_port_admits_only_that_port() -> None:
    assert _admits("10.0.0.5:8000", "10.0.0.5:8000")
    assert not _admits("10.0.0.5:8000", "10.0.0.5:8001")
    assert not _admits("10.0.0.5:8000", "10.0.0.5")  # port 80 by default
    assert _admits("desk.example:80", "desk.example")
    assert _admits("desk.example:443", "desk.example", default_port=443)  # https


def test_a_leading_wildcard_admits_the_names_below_the_domain_only() -> None:
    assert _admits("*.ops.example", "a.ops.example")
    assert _admits("*.ops.example", "b.a.ops.example:9000")
    assert not _admits("*.ops.example", "ops.example")
    assert not _admits("*.ops.example", "evilops.example")
    assert _admits("*.ops.example:8000", "a.ops.example:8000")
    assert not _admits("*.ops.example:8000", "a.ops.example:8001")
    assert _admits("*", "anything.example:1")


@pytest.mark.parametrize("entry", ["desk.*", "a*.example", "*.[::1]", "http://desk.example", "desk example"])
def test_malformed_entries_are_refused_by_the_settings(entry: str) -> None:
    with pytest.raises(ValidationError, match="allowed_hosts"):
        Settings(allowed_hosts=["desk.example", entry])


def test_the_loopback_defaults_carry_the_port() -> None:
    defaults = loopback_patterns(8123)
    assert [str(p) for p in defaults] == ["localhost:8123", "127.0.0.1:8123", "[::1]:8123"]
    assert admitted(parse_host("[::1]:8123"), defaults, 80)
    assert not admitted(parse_host("localhost"), defaults, 80)  # port 80 is not 8123
    assert admitted(parse_host("localhost"), loopback_patterns(80), 80)  # the bare names on port 80
    assert not admitted(parse_host("evil.example:8123"), defaults, 80)


def test_the_defaults_add_the_bound_address_but_not_a_wildcard_one() -> None:
    assert [str(p) for p in loopback_patterns(8000, "0.0.0.0")] == [
        "localhost:8000", "127.0.0.1:8000", "[::1]:8000"
    ]  # fmt: skip
    assert [str(p) for p in loopback_patterns(8000, "::")][-1] == "[::1]:8000"
    assert [str(p) for p in loopback_patterns(8000, "10.1.2.3")][-1] == "10.1.2.3:8000"
    assert [str(p) for p in loopback_patterns(8000, "fd00::5")][-1] == "[fd00::5]:8000"
    assert len(loopback_patterns(8000, "127.0.0.1")) == 3  # no duplicate
