"""Text the database can store.

PostgreSQL stores no U+0000 (NUL) in a ``text`` column, nor in a JSONB string (``\\u0000``
"cannot be converted to text"), and psycopg cannot encode a lone UTF-16 surrogate
(U+D800-U+DFFF, which a JSON ``\\ud800`` escape decodes to in Python) as UTF-8; SQLite's driver
cannot encode a surrogate either. Text holding either is refused at the API's edge (the path,
the query, the headers and the JSON body), before it reaches a query, so the service answers
the same on both databases.
"""

from __future__ import annotations

import re

_UNSTORABLE = re.compile("[\x00\ud800-\udfff]")


def unstorable_character(text: str) -> str | None:
    """Why ``text`` cannot be stored, naming its first such character, or None if it can."""
    match = _UNSTORABLE.search(text)
    if match is None:
        return None
    code, at = ord(match.group()), match.start()
    if code == 0:
        return f"U+0000 (NUL) at character {at} cannot be stored"
    return f"U+{code:04X} (a lone UTF-16 surrogate, not a character) at character {at} cannot be stored"
