"""VDA 5050 v2 messages and sarplan's field reports, both ways (``sarplan bridge mqtt`` reads
them, ``sarplan simulate --mqtt`` writes them).

A ``state`` message (topic ``{interface}/v2/{manufacturer}/{serialNumber}/state``) becomes a
report (the README gives the mapping): ``headerId`` the seq, ``timestamp`` the time,
``agvPosition.x``/``.y`` the position in the plan's local frame (the map the robots localise in
is the plan's), ``batteryState.batteryCharge`` the charge in percent, ``errors[].errorLevel``
WARNING or FATAL the level. The state is "error" with a FATAL error, "exploring" while
``driving``, else "idle"; a robot the bridge was told is lost stays "lost". A ``connection``
message's ``connectionState`` OFFLINE or CONNECTIONBROKEN (a last will) means the robot is not
heard from any more.
"""

from __future__ import annotations

from datetime import datetime, timedelta
from typing import Any

from app.planner.types.timebase import iso8601

BROKEN = frozenset({"OFFLINE", "CONNECTIONBROKEN"})


class NotAState(ValueError):
    """A message that is not a VDA 5050 state sarplan can read (the reason in words)."""


def topic_key(topic: str) -> tuple[str, str, str] | None:
    """(manufacturer, serialNumber, kind) of a VDA 5050 v2 topic, or None for another topic."""
    parts = topic.split("/")
    if len(parts) < 5 or parts[-4] != "v2":
        return None
    return parts[-3], parts[-2], parts[-1]


def report_of_state(message: dict[str, Any], robot_id: int) -> dict[str, Any]:
    """The sarplan report of a VDA 5050 state message (NotAState when a field is missing)."""
    try:
        position = message["agvPosition"]
        battery = message["batteryState"]
        report: dict[str, Any] = {
            "robot_id": robot_id,
            "seq": message["headerId"],
            "timestamp": message["timestamp"],
            "x_m": position["x"],
            "y_m": position["y"],
            "battery": {"percent": battery["batteryCharge"]},
        }
    except (KeyError, TypeError) as exc:
        raise NotAState(f"not a VDA 5050 state: {exc!r} is missing") from None
    errors = []
    for error in message.get("errors") or []:
        level = {"WARNING": "warning", "FATAL": "fatal"}.get(str(error.get("errorLevel", "")).upper())
        if level is None:
            continue
        errors.append(
            {
                "level": level,
                "type": (error.get("errorType") or None) and str(error["errorType"])[:100],
                "description": (error.get("errorDescription") or None)
                and str(error["errorDescription"])[:500],
            }
        )
    report["errors"] = errors
    fatal = any(e["level"] == "fatal" for e in errors)
    report["state"] = "error" if fatal else ("exploring" if message.get("driving") else "idle")
    return report


def state_of_report(
    report: dict[str, Any], manufacturer: str, serial: str, t0: datetime, time_scale: float, capacity_j: float
) -> dict[str, Any]:
    """A VDA 5050 state message carrying a simulated report (its t_s as a timestamp on the
    execution's clock, its charge as a percentage of ``capacity_j``)."""
    moment = t0 + timedelta(seconds=report["t_s"] / time_scale)
    battery = report["battery"]
    percent = battery["percent"] if "percent" in battery else 100.0 * battery["charge_j"] / capacity_j
    capacity_percent = min(100.0, max(0.0, round(percent, 6)))
    return {
        "headerId": report["seq"],
        "timestamp": iso8601(moment),
        "version": "2.0.0",
        "manufacturer": manufacturer,
        "serialNumber": serial,
        "orderId": "",
        "orderUpdateId": 0,
        "lastNodeId": "",
        "lastNodeSequenceId": 0,
        "driving": report["state"] == "exploring",
        "operatingMode": "AUTOMATIC",
        "agvPosition": {"x": report["x_m"], "y": report["y_m"], "theta": 0.0, "mapId": "sarplan",
                        "positionInitialized": True},
        "batteryState": {"batteryCharge": capacity_percent, "charging": False},
        "errors": [],
        "safetyState": {"eStop": "NONE", "fieldViolation": False},
        "nodeStates": [],
        "edgeStates": [],
        "actionStates": [],
        "information": [],
    }  # fmt: skip


def connection_message(
    manufacturer: str, serial: str, state: str, moment: datetime, seq: int
) -> dict[str, Any]:
    """A VDA 5050 connection message (``ONLINE``, ``OFFLINE`` or ``CONNECTIONBROKEN``)."""
    return {
        "headerId": seq,
        "timestamp": iso8601(moment),
        "version": "2.0.0",
        "manufacturer": manufacturer,
        "serialNumber": serial,
        "connectionState": state,
    }
