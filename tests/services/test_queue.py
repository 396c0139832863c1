"""What the reconciler learns from the real Redis broker: how many sends wait in the queue."""

from __future__ import annotations

import uuid

import redis

from app.config import Settings
from app.services.queue import CeleryDispatcher, celery_config


def test_waiting_counts_the_messages_in_the_queue(redis_url: str) -> None:
    queue = f"sarplan-test-waiting-{uuid.uuid4().hex[:8]}"
    dispatcher = CeleryDispatcher(Settings(broker_url=redis_url, task_queue=queue))
    try:
        assert dispatcher.waiting() == 0
        dispatcher.send(str(uuid.uuid4()))
        dispatcher.send(str(uuid.uuid4()))
        assert dispatcher.waiting() == 2
    finally:
        dispatcher.close()
        client = redis.Redis.from_url(redis_url)
        client.delete(queue, *client.keys(f"_kombu.binding*{queue}*"))
        client.close()


def test_waiting_is_unknown_when_the_broker_cannot_be_read() -> None:
    dispatcher = CeleryDispatcher(Settings(broker_url="redis://127.0.0.1:1/0"))
    try:
        assert dispatcher.waiting() is None
    finally:
        dispatcher.close()


def test_workers_never_reserve_more_messages_than_they_can_run() -> None:
    """The reconciler counts only the messages waiting in the queue (see CeleryDispatcher.waiting):
    a worker must not reserve any ahead of a free planning process, after a reconnect neither,
    and must not cancel its running missions when the broker goes away."""
    config = celery_config(Settings(broker_url="redis://127.0.0.1:6379/0"))
    assert config["worker_disable_prefetch"] is True
    assert config["worker_prefetch_multiplier"] == 1
    assert config["task_acks_late"] is True
    assert config["worker_cancel_long_running_tasks_on_connection_loss"] is False
    assert config["broker_connection_retry_on_startup"] is True
    assert config["broker_connection_max_retries"] is None
