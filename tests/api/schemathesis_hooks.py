"""schemathesis hooks for ``tests/api/test_schemathesis.py``: NUL characters in generated text.

schemathesis may put a NUL in any generated string (``allow-x00``), but hypothesis draws it
about as often as any other character: a run of thousands of requests sent not one NUL in a
path and only a few in bodies that were invalid anyway, so the 500s that NUL gave on PostgreSQL
(``GET /missions/a%00b``, a mission's name) went unseen. Here one in :data:`ONE_IN` generated
path-parameter sets, query strings and JSON bodies gets a NUL inserted into one of its strings,
chosen by hypothesis draws, so the run stays deterministic and its failures shrink. The rest of
the request is as generated: a valid body with a NUL in its name reaches the database.
"""

from __future__ import annotations

import copy
from typing import Any

import schemathesis
from hypothesis import strategies as st

ONE_IN = 5

Location = tuple[str | int, ...]


def string_locations(value: Any) -> list[Location]:
    """Where ``value`` (a JSON-like document) holds strings, in document order."""
    found: list[Location] = []
    stack: list[tuple[Location, Any]] = [((), value)]
    while stack:
        where, node = stack.pop()
        if isinstance(node, str):
            found.append(where)
        elif isinstance(node, dict):
            stack.extend(((*where, k), v) for k, v in reversed(node.items()))
        elif isinstance(node, list):
            stack.extend(((*where, i), v) for i, v in reversed(list(enumerate(node))))
    return found


def with_nul(value: Any, where: Location, at: int) -> Any:
    """A copy of ``value`` whose string at ``where`` has a NUL inserted before character ``at``
    (modulo its length + 1)."""
    if not where:
        text = str(value)
        at %= len(text) + 1
        return f"{text[:at]}\x00{text[at:]}"
    changed = copy.deepcopy(value)
    parent = changed
    for step in where[:-1]:
        parent = parent[step]
    parent[where[-1]] = with_nul(parent[where[-1]], (), at)
    return changed


def _sometimes_with_nul(value: Any) -> st.SearchStrategy[Any]:
    locations = string_locations(value)
    if not locations:
        return st.just(value)
    return st.tuples(st.integers(0, ONE_IN - 1), st.sampled_from(locations), st.integers(0, 64)).map(
        lambda drawn: with_nul(value, drawn[1], drawn[2]) if drawn[0] == 0 else value
    )


@schemathesis.hook
def flatmap_path_parameters(context: Any, path_parameters: Any) -> st.SearchStrategy[Any]:
    return _sometimes_with_nul(path_parameters)


@schemathesis.hook
def flatmap_query(context: Any, query: Any) -> st.SearchStrategy[Any]:
    return _sometimes_with_nul(query)


@schemathesis.hook
def flatmap_body(context: Any, body: Any) -> st.SearchStrategy[Any]:
    return _sometimes_with_nul(body)
