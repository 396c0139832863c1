"""The time base of a scenario, in exact arithmetic: epoch length, instants N, instant times.

Every count comes from the values as written, never from a rounded float quotient. A number in
a scenario is read as the shortest decimal that prints as it (``repr``): 1.5 m/s is 3/2 and 100 m
is 100, so the epoch ``cell_size_m / speed_mps`` is exactly 200/3 s, and a TRT of 600 s holds

    N = floor(TRT / epoch_s) = floor(TRT * speed_mps / cell_size_m) = floor(600 * 1.5 / 100) = 9

instants. (The float 100 / 1.5 is 66.66666666666667, a little above 200/3, and 600 divided by it
is 8.999999999999998: a float quotient would lose an instant.) When ``epoch_s`` is given it is
used as written. Instant times t * epoch_s and energies P * epoch_s are computed from the exact
epoch and rounded once to a float.

K = ceil(ERR * F) (eq. 1) is rounded the same way: 0.7 * 10 is 7, not 7.000000000000001.

With a ``start_time`` (deployment, t_1) an instant's absolute time is start_time + time_s, to the
microsecond, written in UTC (:func:`clock_time`).
"""

from __future__ import annotations

import math
from datetime import UTC, datetime, timedelta
from fractions import Fraction


def exact(value: float) -> Fraction:
    """The decimal a float is written as (its ``repr``), exactly. Not finite: ValueError."""
    if not math.isfinite(value):
        raise ValueError(f"{value!r} is not a finite number")
    return Fraction(repr(value))


def epoch_fraction(cell_size_m: float, speed_mps: float, epoch_s: float | None) -> Fraction:
    """The epoch length [s]: ``epoch_s`` as written, else cell_size_m / speed_mps exactly."""
    if epoch_s is not None:
        return exact(epoch_s)
    return exact(cell_size_m) / exact(speed_mps)


def instants(trt_s: float, epoch: Fraction) -> int:
    """N = floor(TRT / epoch_s), exactly (0 when TRT is shorter than one epoch)."""
    return math.floor(exact(trt_s) / epoch)


def required_cells(rate: float, free: int) -> int:
    """K = ceil(ERR * F) of eq. 1, exactly."""
    return math.ceil(exact(rate) * free)


def seconds(epochs: int, epoch: Fraction) -> float:
    """``epochs`` * epoch_s [s], rounded once: the time of 0-based instant ``epochs``."""
    return float(epochs * epoch)


def joules(power_w: float, epoch: Fraction) -> float:
    """power_w * epoch_s [J]: a power of Table I drawn over one epoch (eq. 8), rounded once."""
    return float(exact(power_w) * epoch)


def iso8601(moment: datetime) -> str:
    """An aware datetime as RFC 3339 (ISO 8601): seconds, microseconds when there are any, and
    its offset, ``Z`` for UTC."""
    text = moment.isoformat()
    return text.removesuffix("+00:00") + "Z" if text.endswith("+00:00") else text


def clock_time(start_time: datetime, time_s: float) -> str:
    """The instant ``time_s`` seconds after ``start_time`` (an aware datetime), in UTC."""
    return iso8601((start_time + timedelta(seconds=time_s)).astimezone(UTC))
