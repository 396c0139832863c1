"""What the app serves at a request's path: its methods (from the router) and the operation the
OpenAPI document describes there.

Starlette answers a 405 with the methods of the first route whose path matched; a path served
by several routes (``GET /missions`` and ``POST /missions``) needs the union of them all. The
router is asked through ``BaseRoute.matches`` alone, once per method, which holds for every
kind of route (FastAPI's included routers too) without reading their internals.
"""

from __future__ import annotations

import re
import weakref
from dataclasses import dataclass
from typing import Any

from starlette.routing import BaseRoute, Match
from starlette.types import Scope

SAFE_METHODS = frozenset({"GET", "HEAD", "OPTIONS"})
_PROBED = ("DELETE", "GET", "PATCH", "POST", "PUT")


def _routes(scope: Scope) -> list[BaseRoute]:
    return list(getattr(getattr(scope.get("app"), "router", None), "routes", []))


def _match(routes: list[BaseRoute], scope: Scope, method: str) -> Match:
    probe = {**scope, "type": "http", "method": method}
    best = Match.NONE
    for route in routes:
        match, _ = route.matches(probe)
        if match is Match.FULL:
            return match
        if match is Match.PARTIAL:
            best = match
    return best


def path_exists(scope: Scope) -> bool:
    """Whether any route serves the request's path (with some method)."""
    return _match(_routes(scope), scope, scope["method"]) is not Match.NONE


def allowed_methods(scope: Scope) -> list[str]:
    """Every method served at the request's path, HEAD wherever GET is (the HEAD middleware
    answers it)."""
    routes = _routes(scope)
    methods = {m for m in _PROBED if _match(routes, scope, m) is Match.FULL}
    if "GET" in methods:
        methods.add("HEAD")
    return sorted(methods)


@dataclass(frozen=True)
class Operation:
    path: str
    """The OpenAPI path template, e.g. ``/missions/{mission_id}``."""
    method: str
    """Lower case, as in the document."""
    spec: dict[str, Any]


class Operations:
    """The operations of an OpenAPI document, found by a request's path and method."""

    def __init__(self, openapi: dict[str, Any]) -> None:
        templates = []
        for path, item in openapi.get("paths", {}).items():
            parts = re.split(r"\{[^}/]+\}", path)
            names = re.findall(r"\{([^}/]+)\}", path)
            regex = re.compile("([^/]+)".join(re.escape(part) for part in parts) + r"\Z")
            templates.append((len("".join(parts)), path, regex, item, names))
        # A literal segment wins over a parameter (as a route declared first would).
        templates.sort(key=lambda t: -t[0])
        self._templates = [(path, regex, item, names) for _, path, regex, item, names in templates]

    def find(self, path: str, method: str) -> Operation | None:
        for template, regex, item, _ in self._templates:
            if regex.match(path):
                spec = item.get(method.lower())
                return Operation(template, method.lower(), spec) if spec is not None else None
        return None

    def path_parameters(self, path: str) -> dict[str, str]:
        """The path parameters in ``path`` by the first template that matches it (whatever the
        method); none for a path that the document does not describe."""
        for _, regex, _, names in self._templates:
            match = regex.match(path)
            if match:
                return dict(zip(names, match.groups(), strict=True))
        return {}


_OPERATIONS: weakref.WeakKeyDictionary[Any, Operations] = weakref.WeakKeyDictionary()


def operations_of(scope: Scope) -> Operations:
    """The operations of the request's app, from its OpenAPI document; built once per app."""
    app = scope["app"]
    operations = _OPERATIONS.get(app)
    if operations is None:
        operations = _OPERATIONS[app] = Operations(app.openapi())
    return operations


def route_path(scope: Scope) -> str:
    """The request's path below the app's root path (what the OpenAPI document's paths name)."""
    path: str = scope["path"]
    root: str = scope.get("root_path", "")
    return path[len(root) :] if root and path.startswith(root) else path
