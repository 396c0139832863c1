"""A study's grid: the keys of ``vary``, the points of their product, each point's scenario, and
where in the request each problem of a point lies.

A point's scenario document shares every part of the base scenario that it does not change (the
objects on the way to a varied field are copied, nothing else), so a study of many points of a
large scenario costs little memory; nothing here or downstream changes a document.
"""

from __future__ import annotations

import json
import math
from collections.abc import Callable, Iterator, Mapping, Sequence
from dataclasses import dataclass
from typing import Any, TypeVar

from pydantic import JsonValue, ValidationError

from app.planner.compile.grid import scenario_work
from app.planner.types.errors import FieldIssue, InvalidScenarioError
from app.planner.types.issues import field_issues
from app.planner.types.limits import PlannerLimits
from app.planner.types.scenario import MixedFleet, Scenario, parse_scenario
from app.planner.types.study import (
    PATH,
    PROFILE_KEY,
    InvalidStudyError,
    StudyRequest,
    key_paths,
)

Path = tuple[str, ...]
T = TypeVar("T")

MAX_FAILING_POINTS = 5
"""Validation of a study's points stops after this many failing points: the answer reports
their problems and how many points were not checked."""


@dataclass(frozen=True)
class StudyKey:
    """One key of ``vary``: the paths it sets and its values (for several paths, each value is a
    list of one value per path)."""

    name: str
    paths: tuple[Path, ...]
    values: tuple[JsonValue, ...]

    def assignments(self, value: JsonValue) -> list[tuple[Path, JsonValue]]:
        if len(self.paths) == 1:
            return [(self.paths[0], value)]
        assert isinstance(value, list)
        return list(zip(self.paths, value, strict=True))


@dataclass(frozen=True)
class StudyPoint:
    index: int
    choice: tuple[int, ...]
    """The index of this point's value in each key's list."""
    parameters: dict[str, JsonValue]
    """{key: value} under the keys of ``vary``."""
    profile: str
    """The point's fleet profile name (a mix's names joined by '+')."""
    scenario: Scenario | None = None
    """The point's validated scenario (:func:`parse_study`; None from :func:`expand_study`)."""


@dataclass(frozen=True)
class Study:
    request: StudyRequest
    keys: tuple[StudyKey, ...]
    points: tuple[StudyPoint, ...]

    @property
    def name(self) -> str:
        return self.request.name

    @property
    def curve_fleet_sizes(self) -> list[int] | None:
        return list(self.request.curves.fleet_sizes) if self.request.curves is not None else None

    def document(self, point: StudyPoint) -> dict[str, Any]:
        """The point's scenario document: the base with the point's values set."""
        return point_document(self.request.scenario, self.keys, point.choice)

    def scenario(self, point: StudyPoint) -> Scenario:
        if point.scenario is None:
            raise ValueError("the study was expanded without validation; use parse_study")
        return point.scenario


# --- the grid ----------------------------------------------------------------------------------


def choices(counts: Sequence[int]) -> Iterator[tuple[int, ...]]:
    """Every choice of one value per key, the last key fastest (itertools.product's order)."""
    total = math.prod(counts)
    for index in range(total):
        yield choice_of(index, counts)


def choice_of(index: int, counts: Sequence[int]) -> tuple[int, ...]:
    """Point ``index``'s value of each key (its mixed-radix digits, the last key fastest)."""
    digits = []
    for count in reversed(counts):
        index, digit = divmod(index, count)
        digits.append(digit)
    return tuple(reversed(digits))


def _set(document: dict[str, Any], path: Path, value: JsonValue) -> dict[str, Any]:
    """A copy of ``document`` with ``path`` set: the objects on the way are copied (missing ones
    created), everything else is shared."""
    head, *rest = path
    out = dict(document)
    if not rest:
        out[head] = value
        return out
    child = out.get(head)
    out[head] = _set(child if isinstance(child, dict) else {}, tuple(rest), value)
    return out


def point_document(
    base: Mapping[str, Any], keys: Sequence[StudyKey], choice: Sequence[int]
) -> dict[str, Any]:
    document = dict(base)
    for key, which in zip(keys, choice, strict=True):
        for path, value in key.assignments(key.values[which]):
            document = _set(document, path, value)
    return document


def profile_label(document: Mapping[str, Any]) -> str:
    """The fleet's profile name(s) as the figures and the table name them."""

    def name(profile: object) -> str:
        if isinstance(profile, str):
            return profile
        if isinstance(profile, dict) and isinstance(profile.get("name"), str):
            return str(profile["name"])
        return "?"

    fleet = document.get("fleet")
    if not isinstance(fleet, dict):
        return "?"
    mix = fleet.get("mix")
    if isinstance(mix, list):
        return "+".join(name(entry.get("profile") if isinstance(entry, dict) else None) for entry in mix)
    return name(fleet.get("profile"))


def _keys_of(request: StudyRequest) -> tuple[StudyKey, ...]:
    return tuple(StudyKey(name, key_paths(name), tuple(values)) for name, values in request.vary.items())


def _points(request: StudyRequest, keys: tuple[StudyKey, ...]) -> list[StudyPoint]:
    counts = [len(key.values) for key in keys]
    points = []
    for index, choice in enumerate(choices(counts)):
        parameters = {key.name: key.values[which] for key, which in zip(keys, choice, strict=True)}
        # Only the fleet is needed for the profile: set the fleet's paths on the base's fleet.
        fleet_keys = [k for k in keys if any(path[0] == "fleet" for path in k.paths)]
        fleet_choice = [choice[keys.index(k)] for k in fleet_keys]
        fleet_doc = point_document({"fleet": request.scenario.get("fleet")}, fleet_keys, fleet_choice)
        points.append(StudyPoint(index, choice, parameters, profile_label(fleet_doc)))
    return points


def expand_study(request: StudyRequest) -> Study:
    """The grid of a request already accepted (no validation: the service reads stored studies)."""
    keys = _keys_of(request)
    return Study(request, keys, tuple(_points(request, keys)))


# --- validation --------------------------------------------------------------------------------


def _request_of(data: object) -> StudyRequest:
    try:
        return StudyRequest.model_validate(data)
    except ValidationError as exc:
        raise InvalidStudyError(field_issues(exc, _user_loc)) from None


def _user_loc(raw: tuple[int | str, ...]) -> tuple[str | int, ...]:
    """The part of pydantic's location the user wrote: the field, a vary key and its item, a
    curve size (JsonValue's own union members are left out)."""
    depth = {"vary": 3, "scenario": 2, "curves": 3}.get(str(raw[0]) if raw else "", 1)
    return tuple(raw[:depth])


def _canonical(value: JsonValue) -> str:
    return json.dumps(value, sort_keys=True, separators=(",", ":"))


def _key_issues(request: StudyRequest, keys: Sequence[StudyKey]) -> list[FieldIssue]:
    """Problems of the keys themselves: syntax, overlaps, the shape and distinctness of their
    values, and paths the base scenario cannot take."""
    issues: list[FieldIssue] = []
    base = request.scenario
    taken: dict[Path, str] = {}
    for key in keys:
        where = ("vary", key.name)
        parts = key.name.split(",")
        if not all(PATH.match(part) for part in parts):
            issues.append(
                FieldIssue(
                    where,
                    "not a dotted path of scenario fields (e.g. fleet.profile; several joined by commas)",
                )
            )
            continue
        for path in key.paths:
            for other, owner in taken.items():
                if path[: len(other)] == other or other[: len(path)] == path:
                    what = "sets " + ".".join(path) if owner != key.name else "repeats " + ".".join(path)
                    issues.append(FieldIssue(where, f"{what}, which key {owner!r} sets too"))
            taken[path] = key.name
            issues += [FieldIssue(where, message) for message in _path_problems(base, path)]
        seen: dict[str, int] = {}
        for i, value in enumerate(key.values):
            if len(key.paths) > 1 and not (isinstance(value, list) and len(value) == len(key.paths)):
                n = len(key.paths)
                issues.append(
                    FieldIssue((*where, i), f"give a list of {n} values, one for each path of the key")
                )
                continue
            canonical = _canonical(value)
            if canonical in seen:
                issues.append(FieldIssue((*where, i), f"the same value as item {seen[canonical]}"))
            seen.setdefault(canonical, i)
    return issues


def _path_problems(base: Mapping[str, Any], path: Path) -> list[str]:
    node: object = base
    for depth, segment in enumerate(path[:-1]):
        assert isinstance(node, dict)
        child = node.get(segment)
        if child is None:
            return []  # created by the point
        if not isinstance(child, dict):
            parent = ".".join(path[: depth + 1])
            return [f"{parent} is not an object in the base scenario, so {'.'.join(path)} cannot be set"]
        if depth == 0 and segment == "fleet" and "mix" in child and path[1] in ("profile", "available"):
            return [
                f"the base scenario's fleet is a mix (fleet.mix), which has no {path[1]}; vary "
                "fleet with whole fleet objects instead"
            ]
        node = child
    return []


def _limit_issues(request: StudyRequest, keys: Sequence[StudyKey], limits: PlannerLimits) -> list[FieldIssue]:
    issues = []
    counts = [len(key.values) for key in keys]
    total = math.prod(counts)
    if total > limits.max_study_points:
        what = f"{total} points ({' x '.join(map(str, counts))})"
        issues.append(
            FieldIssue(
                ("vary",), f"{what}; this service's limit is {limits.max_study_points} (max_study_points)"
            )
        )
    if request.curves is not None:
        sizes = request.curves.fleet_sizes
        if len(sizes) > limits.max_curve_fleet_sizes:
            issues.append(
                FieldIssue(
                    ("curves", "fleet_sizes"),
                    f"{len(sizes)} fleet sizes; this service's limit is {limits.max_curve_fleet_sizes} "
                    "(max_curve_fleet_sizes)",
                )
            )
        first: dict[int, int] = {}
        for i, size in enumerate(sizes):
            if size in first:
                issues.append(
                    FieldIssue(("curves", "fleet_sizes", i), f"the same fleet size as item {first[size]}")
                )
            first.setdefault(size, i)
            if size > limits.max_fleet_size:
                issues.append(
                    FieldIssue(
                        ("curves", "fleet_sizes", i),
                        f"{size} robots; this service's limit is {limits.max_fleet_size} (max_fleet_size)",
                    )
                )
    return issues


def _describe(point: StudyPoint) -> str:
    values = ", ".join(f"{key} = {_canonical(value)}" for key, value in point.parameters.items())
    return f"point {point.index} ({values})"


def locate_issues(
    study: Study, failures: Mapping[int, Sequence[FieldIssue]], checked: Sequence[int] | None = None
) -> list[FieldIssue]:
    """Where in the study request each problem of a point's scenario lies.

    ``failures`` maps a point's index to the issues of its scenario (locations inside the
    scenario). An issue at or under a varied field is the value's: ``/vary/<key>/<i>`` (and
    ``/<j>`` for the j-th path of a combined key). Any other issue is the base's
    (``/scenario/...``) when every point has it; else, when the points that have it are exactly
    those with some values of one key, those values' (``/vary/<key>/<i>``, the field named in the
    message); else the combination's (``/vary``, the message naming each point and its values).

    ``checked``: the indices of the points validated, when validation stopped early (None: every
    point). The rules above then read "every point checked", and one more issue at ``/vary`` says
    how many points were not checked.
    """
    examined = [study.points[i] for i in checked] if checked is not None else list(study.points)
    by_path = {path: (k, j) for k, key in enumerate(study.keys) for j, path in enumerate(key.paths)}
    located: list[FieldIssue] = []
    elsewhere: dict[tuple[tuple[str | int, ...], str], list[int]] = {}
    for index in sorted(failures):
        point = study.points[index]
        for issue in failures[index]:
            hit = next(((path, kj) for path, kj in by_path.items() if issue.loc[: len(path)] == path), None)
            if hit is None:
                elsewhere.setdefault((issue.loc, issue.message), []).append(index)
                continue
            path, (k, j) = hit
            key = study.keys[k]
            loc: tuple[str | int, ...] = ("vary", key.name, point.choice[k])
            if len(key.paths) > 1:
                loc = (*loc, j)
            located.append(FieldIssue(loc, _with_field(issue, path)))
    for (loc, message), indices in elsewhere.items():
        issue = FieldIssue(loc, message)
        if len(indices) == len(examined):
            located.append(FieldIssue(("scenario", *loc), message))
            continue
        having = set(indices)
        explained = False
        for k, key in enumerate(study.keys):
            values = sorted({study.points[i].choice[k] for i in having})
            if all(p.index in having for p in examined if p.choice[k] in values):
                located += [FieldIssue(("vary", key.name, v), f"{issue.field}: {message}") for v in values]
                explained = True
                break
        if not explained:
            located += [
                FieldIssue(("vary",), f"{_describe(study.points[i])}: {issue.field}: {message}")
                for i in indices
            ]
    unchecked = len(study.points) - len(examined)
    if unchecked:
        located.append(
            FieldIssue(
                ("vary",),
                f"{unchecked} more point(s) were not checked: validation stops after the first "
                f"{len(failures)} failing points",
            )
        )
    return _dedupe(located)


def check_points(study: Study, check: Callable[[StudyPoint], T]) -> list[T]:
    """``check(point)`` of every point in order (it raises InvalidScenarioError for a bad one),
    stopping after :data:`MAX_FAILING_POINTS` failing points; InvalidStudyError locating the
    problems found (:func:`locate_issues`), else every point's result."""
    results: list[T] = []
    failures: dict[int, Sequence[FieldIssue]] = {}
    checked: list[int] = []
    for point in study.points:
        checked.append(point.index)
        try:
            results.append(check(point))
        except InvalidStudyError:
            raise  # the study's own problem (its limits), not the point's
        except InvalidScenarioError as exc:
            failures[point.index] = exc.issues
            if len(failures) == MAX_FAILING_POINTS:
                break
    if failures:
        raise InvalidStudyError(locate_issues(study, failures, checked))
    return results


def _with_field(issue: FieldIssue, path: Path) -> str:
    """The message, naming the field when it lies below the varied one."""
    if len(issue.loc) == len(path):
        return issue.message
    return f"{issue.field}: {issue.message}"


def _dedupe(issues: list[FieldIssue]) -> list[FieldIssue]:
    seen: set[tuple[tuple[str | int, ...], str]] = set()
    out = []
    for issue in issues:
        if (issue.loc, issue.message) not in seen:
            seen.add((issue.loc, issue.message))
            out.append(issue)
    return out


@dataclass
class _StudyWork:
    """The validation work of a study's points so far, against ``max_validation_work``."""

    limits: PlannerLimits
    points: int
    total: int = 0

    def add(self, point: StudyPoint, work: int) -> None:
        self.total += work
        limit = self.limits.max_validation_work
        if self.total > limit:
            counted = point.index + 1
            what = (
                f"the first {counted} of the study's {self.points} points take {self.total} units of "
                f"validation work together (point {point.index} alone {work}: rasterising, free cells, "
                "positions, blocked cells and obstacles); use fewer points, larger cells or "
                "smaller areas"
            )
            raise InvalidStudyError(
                [FieldIssue(("vary",), f"{what}; this service's limit is {limit} (max_validation_work)")]
            )


def parse_study(data: object, limits: PlannerLimits | None = None) -> Study:
    """Validate a study request and expand its grid: every point's scenario is validated with
    :func:`parse_scenario`. Raise :class:`InvalidStudyError` naming each bad field of the
    request (see :func:`locate_issues`); the request-level problems (keys, limits, curve sizes)
    are reported before any point is built. The points' validation work
    (:func:`app.planner.compile.grid.scenario_work`) is added up as they are parsed, and the
    study is refused as soon as it exceeds ``max_validation_work``, before any is rasterised;
    parsing stops after :data:`MAX_FAILING_POINTS` failing points."""
    limits = limits or PlannerLimits()
    request = _request_of(data)
    keys = _keys_of(request)
    issues = _key_issues(request, keys) + _limit_issues(request, keys, limits)
    if issues:
        raise InvalidStudyError(issues)
    study = expand_study(request)
    work = _StudyWork(limits, len(study.points))

    def parsed(point: StudyPoint) -> StudyPoint:
        scenario = parse_scenario(study.document(point), limits)
        work.add(point, scenario_work(scenario, limits).total)
        return StudyPoint(point.index, point.choice, point.parameters, point.profile, scenario)

    points = check_points(study, parsed)
    study = Study(request, keys, tuple(points))
    if request.curves is not None:
        mixed = [p for p in study.points if isinstance(study.scenario(p).fleet, MixedFleet)]
        if mixed:
            which = ", ".join(str(p.index) for p in mixed[:5]) + (", ..." if len(mixed) > 5 else "")
            raise InvalidStudyError(
                [
                    FieldIssue(
                        ("curves",),
                        f"the fleet of point(s) {which} is a mix: coverage curves are for a fleet of "
                        "one profile (vary fleet.profile instead)",
                    )
                ]
            )
    return study


def figure_names(study: Study) -> list[str]:
    """The study's figures: ``fleet_size-<key>`` for each varied key but the profile (which is
    drawn as one line per value; alone, it is the axis), named by a combined key's first path;
    ``curves`` when the study asks for curves."""
    return figure_names_of([key.name for key in study.keys], curves=study.request.curves is not None)


def figure_names_of(vary_keys: Sequence[str], *, curves: bool) -> list[str]:
    """:func:`figure_names` from the keys of ``vary`` in order and whether curves are asked for
    (a listing of studies knows these without reading their requests)."""
    keys = [name for name in vary_keys if name != PROFILE_KEY] or list(vary_keys)
    names = [f"fleet_size-{'.'.join(key_paths(name)[0])}" for name in keys]
    if curves:
        names.append("curves")
    return names
