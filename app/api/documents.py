"""Serving a succeeded mission's stored documents (:mod:`app.services.documents`): the JSON plan,
its exports, figures and map, as bytes rendered once.

A request costs, at most, one query of the document's small columns (its ETags, media type,
sizes; the answer is then remembered, per tenant) and one read of its bytes in the coding asked
for (kept in a bounded in-process LRU). Nothing is rendered or hashed to answer:

- ``Accept-Encoding`` picks brotli, gzip or identity (``Vary: Accept-Encoding``); each coding has
  its own strong ETag, and a matching ``If-None-Match`` is a 304 that never reads the bytes.
- HEAD sends the headers of GET (Content-Length included) without reading the bytes.
- The first request of a document has it rendered by the API's rendering process; concurrent
  requests of the same document wait for that one render (single flight). A client that goes
  away stops waiting, and a render nobody waits for any more is stopped.
"""

from __future__ import annotations

import asyncio
import hashlib
import threading
from collections.abc import Callable
from dataclasses import dataclass, field

from fastapi import Request, Response
from sqlalchemy.engine import Engine
from starlette.concurrency import run_in_threadpool
from starlette.datastructures import MutableHeaders
from starlette.types import Receive

from app.api.cache import DOCUMENT_CACHE_BYTES, LRU, bytes_lru
from app.api.errors import ORIGINAL_METHOD
from app.api.http import accept_ranges, none_match, not_modified_headers, quality, weighted
from app.db import repository as repo
from app.db.engine import read_scope
from app.db.repository import RenderedTag
from app.services.documents import Variant
from app.services.render_process import RenderProcess

TAG_CACHE_ENTRIES = 4096
JSON = "application/json"
CLIENT_CLOSED = 499
"""Status recorded for a request whose client went away before its answer (never sent)."""


def preferred_coding(accept_encoding: str | None, offered: set[str]) -> str:
    """The coding of ``offered`` the client prefers (RFC 9110 sec. 12.5.3): the highest q, then
    br before gzip before identity; identity unless refused, and then still identity (a 406 for
    a download would help nobody)."""
    if not accept_encoding or len(offered) == 1:
        return "identity"
    qs = dict(weighted(accept_encoding))
    star = qs.get("*")

    def q_of(coding: str) -> float:
        if coding in qs:
            return qs[coding]
        if star is not None:
            return star
        return 1.0 if coding == "identity" else 0.0

    ranked = [c for c in ("br", "gzip", "identity") if c in offered and q_of(c) > 0]
    return max(ranked, key=q_of) if ranked else "identity"


@dataclass
class _Flight:
    task: asyncio.Future[list[Variant]]
    canceled: threading.Event
    waiters: int = 0


@dataclass
class StoredDocuments:
    """One API process's access to the stored documents: the rendering process, the renders in
    flight, and what it remembers of documents already stored."""

    engine: Engine
    renderer: RenderProcess
    contents: LRU[tuple[str, ...], bytes] = field(default_factory=lambda: bytes_lru(DOCUMENT_CACHE_BYTES))
    _flights: dict[tuple[str, str], _Flight] = field(default_factory=dict)
    _tag_map: LRU[tuple[str, str, str], dict[str, RenderedTag]] = field(
        default_factory=lambda: LRU(TAG_CACHE_ENTRIES)
    )

    def waiting(self, mission_id: str, name: str) -> int:
        """Requests waiting for the render of this document now (the tests look)."""
        flight = self._flights.get((mission_id, name))
        return flight.waiters if flight is not None else 0

    async def serve(
        self,
        request: Request,
        tenant: str,
        mission_id: str,
        name: str,
        ready: Callable[[], None],
        **headers: str,
    ) -> Response:
        """The answer to a GET (or HEAD) of document ``name`` of the tenant's mission; ``ready``
        raises the plan's 404/409 (it runs only when the document is not stored yet)."""
        tags = await self._tags(tenant, mission_id, name)
        if not tags:
            await run_in_threadpool(ready)
            variants = await self._render(request.receive, mission_id, name)
            if variants is None:
                return Response(status_code=CLIENT_CLOSED)
            for v in variants:
                self.contents.put((mission_id, name, v.coding), v.content)
            tags = {
                v.coding: RenderedTag(v.coding, v.etag, v.media_type, v.filename, len(v.content))
                for v in variants
            }
            self._remember(tenant, mission_id, name, tags)
        tag = tags[preferred_coding(request.headers.get("accept-encoding"), set(tags))]
        media_type, etag = _as_served(request.headers.get("accept"), tag)
        response = Response(media_type=media_type, headers=headers)
        out = MutableHeaders(raw=response.raw_headers)
        out["ETag"] = etag
        if len(tags) > 1:
            out.add_vary_header("Accept-Encoding")
        if tag.coding != "identity":
            out["Content-Encoding"] = tag.coding
        if tag.filename is not None:
            out["Content-Disposition"] = f'attachment; filename="{tag.filename}"'
        if_none_match = request.headers.get("if-none-match")
        if if_none_match is not None and none_match(if_none_match, etag):
            response.status_code = 304
            response.raw_headers = not_modified_headers(response.raw_headers)
            return response
        out["Content-Length"] = str(tag.size_bytes)
        if request.scope.get(ORIGINAL_METHOD) == "HEAD":
            return response  # HeadAsGet drops the body anyway: do not read it
        response.body = await self._content(mission_id, name, tag.coding)
        return response

    async def _tags(self, tenant: str, mission_id: str, name: str) -> dict[str, RenderedTag]:
        remembered = self._tag_map.get((tenant, mission_id, name))
        if remembered is not None:
            return remembered

        def load() -> dict[str, RenderedTag]:
            with read_scope(self.engine) as session:
                return repo.rendered_tags(session, tenant, mission_id, name)

        tags = await run_in_threadpool(load)
        if tags:
            self._remember(tenant, mission_id, name, tags)
        return tags

    def _remember(self, tenant: str, mission_id: str, name: str, tags: dict[str, RenderedTag]) -> None:
        self._tag_map.put((tenant, mission_id, name), tags)

    async def _content(self, mission_id: str, name: str, coding: str) -> bytes:
        key = (mission_id, name, coding)
        content = self.contents.get(key)
        if content is None:

            def load() -> bytes:
                with read_scope(self.engine) as session:
                    stored = repo.rendered_content(session, mission_id, name, coding)
                assert stored is not None, (
                    "documents are stored once and never deleted but with their mission"
                )
                return stored

            content = await run_in_threadpool(load)
            self.contents.put(key, content)
        return content

    async def _render(self, receive: Receive, mission_id: str, name: str) -> list[Variant] | None:
        """The variants of one render of this document, shared by every request that asks for it
        meanwhile; None if this request's client went away first."""
        key = (mission_id, name)
        flight = self._flights.get(key)
        if flight is None or flight.canceled.is_set():
            flight = self._start(key)
        flight.waiters += 1
        gone = asyncio.ensure_future(_disconnected(receive))
        try:
            waited: set[asyncio.Future[object]] = {flight.task, gone}  # type: ignore[arg-type]
            await asyncio.wait(waited, return_when=asyncio.FIRST_COMPLETED)
            return flight.task.result() if flight.task.done() else None
        finally:
            gone.cancel()
            flight.waiters -= 1
            if flight.waiters == 0 and not flight.task.done():
                flight.canceled.set()

    def _start(self, key: tuple[str, str]) -> _Flight:
        canceled = threading.Event()
        task = asyncio.ensure_future(run_in_threadpool(self.renderer.render, *key, canceled))
        flight = _Flight(task, canceled)
        self._flights[key] = flight

        def landed(_: object) -> None:
            if self._flights.get(key) is flight:
                del self._flights[key]
            if not task.cancelled():
                task.exception()  # seen: its waiters have it, or nobody waits (RenderCanceled)

        task.add_done_callback(landed)
        return flight


def _as_served(accept: str | None, tag: RenderedTag) -> tuple[str, str]:
    """The media type and ETag a stored document is sent with: a JSON format (GeoJSON, ...) goes
    as application/json to a client that prefers it (as :class:`app.api.http.ContentNegotiation`
    decides), and another representation has another strong tag."""
    stored = tag.media_type.split(";", 1)[0].strip()
    if accept is None or not stored.endswith("+json"):
        return tag.media_type, tag.etag
    ranges = accept_ranges(accept)
    if quality(JSON, ranges) <= quality(stored, ranges):
        return tag.media_type, tag.etag
    return JSON, '"' + hashlib.sha256(f"{tag.etag} {JSON}".encode()).hexdigest()[:32] + '"'


async def _disconnected(receive: Receive) -> None:
    while (await receive())["type"] != "http.disconnect":
        pass


def stored_documents(request: Request) -> StoredDocuments:
    """This app's :class:`StoredDocuments` (made by the lifespan)."""
    documents: StoredDocuments = request.app.state.documents
    return documents
