"""What the reconciler learns from the real Redis broker: which missions wait in the queue."""

from __future__ import annotations

import uuid

import redis

from app.config import Settings
from app.services.queue import CeleryDispatcher


def test_holding_names_the_missions_waiting_in_the_queue(redis_url: str) -> None:
    queue = f"sarplan-test-holding-{uuid.uuid4().hex[:8]}"
    dispatcher = CeleryDispatcher(Settings(broker_url=redis_url, task_queue=queue))
    waiting, other = str(uuid.uuid4()), str(uuid.uuid4())
    try:
        assert dispatcher.holding([waiting]) == set()
        dispatcher.send(waiting)
        assert dispatcher.holding([waiting, other]) == {waiting}
    finally:
        dispatcher.close()
        client = redis.Redis.from_url(redis_url)
        client.delete(queue, *client.keys(f"_kombu.binding*{queue}*"))
        client.close()


def test_holding_is_empty_when_the_broker_cannot_be_read() -> None:
    dispatcher = CeleryDispatcher(Settings(broker_url="redis://127.0.0.1:1/0"))
    try:
        assert dispatcher.holding([str(uuid.uuid4())]) == set()
    finally:
        dispatcher.close()
