"""Server-Sent Events (issue 21) from a real ``sarplan serve`` (a streamed answer needs a real
server): a mission's stream follows it to its end; an execution's stream sends its reports,
alerts and state, resumes after ``Last-Event-ID`` with exactly the reports after it, and beats
when idle; the per-key stream limit; the authorisation of the resource's GET; and the Redis
wake-ups that carry a change from one API process to the streams of another."""

from __future__ import annotations

import asyncio
import itertools
import json
import time
from collections.abc import Iterator
from typing import Any

import httpx
import redis

from app.services.notify import RedisNotifier, execution_channel
from tests.api.test_executions import _on_plan, block
from tests.conftest import FINISHED
from tests.faults.procs import ApiServer


def _events(response: httpx.Response) -> Iterator[dict[str, Any]]:
    """The events of a stream as they come: {"event", "id", "data"}, or {"comment"}."""
    event: dict[str, Any] = {}
    for line in response.iter_lines():
        if line.startswith(":"):
            yield {"comment": line[1:].strip()}
        elif line.startswith("event: "):
            event["event"] = line[7:]
        elif line.startswith("id: "):
            event["id"] = line[4:]
        elif line.startswith("data: "):
            event["data"] = event.get("data", "") + line[6:]
        elif line == "" and "event" in event:
            yield event
            event = {}


def _planned(client: httpx.Client) -> tuple[str, dict[str, Any]]:
    mission_id = client.post("/missions", json=block()).json()["id"]
    with client.stream("GET", f"/missions/{mission_id}/events") as stream:
        assert stream.status_code == 200 and stream.headers["content-type"].startswith("text/event-stream")
        assert "etag" not in stream.headers
        statuses, ids = [], []
        for event in _events(stream):
            if event.get("event") == "mission":
                statuses.append(json.loads(event["data"])["status"])
                ids.append(event["id"])
                if statuses[-1] in FINISHED:
                    break
    assert statuses[-1] == "succeeded"
    assert all(a != b for a, b in itertools.pairwise(ids))  # an event is a change
    return mission_id, client.get(f"/missions/{mission_id}/plan").json()


def test_an_execution_stream_sends_reports_alerts_and_state_and_resumes(server: ApiServer) -> None:
    with server.client(timeout_s=60) as client:
        mission_id, plan = _planned(client)
        eid = client.post(f"/missions/{mission_id}/executions", json={}).json()["id"]
        robot = plan["robots"][0]
        first = [{**_on_plan(plan, robot, 0, seq=s), "t_s": 0.0} for s in (1, 2)]
        with client.stream("GET", f"/executions/{eid}/events") as stream:
            events = _events(stream)
            kinds = [next(events).get("event")]
            assert kinds == ["execution"]  # the state at once
            assert client.post(f"/executions/{eid}/reports", json={"reports": first}).status_code == 200
            reports = []
            while len(reports) < 2:
                event = next(events)
                if event.get("event") == "report":
                    reports.append(event)
            seqs = [json.loads(e["data"])["seq"] for e in reports]
            assert seqs == [1, 2]
            resume_after = reports[0]["id"]
            lost = {**first[0], "seq": 3, "state": "lost"}
            client.post(f"/executions/{eid}/reports", json={"reports": [lost]})
            event = next(events)
            while event.get("event") != "alert":
                event = next(events)
            assert json.loads(event["data"])["kind"] == "lost"
            # Idle: heartbeats.
            assert any(next(events).get("comment") == "heartbeat" for _ in range(6))
        # Resuming after the first report: exactly the reports after it, then the alerts and state.
        with client.stream(
            "GET", f"/executions/{eid}/events", headers={"Last-Event-ID": resume_after}
        ) as stream:
            events = _events(stream)
            got = []
            while True:
                event = next(events)
                if event.get("event") == "execution":
                    break
                got.append(
                    (event.get("event"), json.loads(event["data"]).get("seq") if "data" in event else None)
                )
        assert got == [("report", 2), ("report", 3), ("alert", None)]


def test_streams_per_key_are_limited_and_follow_the_get_authorisation(server: ApiServer) -> None:
    with server.client(timeout_s=60) as client:
        mission_id = client.post("/missions", json=block()).json()["id"]
        url = f"/missions/{mission_id}/events"
        with client.stream("GET", url) as one, client.stream("GET", url) as two:
            assert (one.status_code, two.status_code) == (200, 200)
            third = client.get(url)
            assert third.status_code == 429 and "SARPLAN_STREAM_MAX_PER_KEY" in third.json()["detail"]
        # The slots are given back once the server sees the streams closed (it learns of that
        # a moment after the client: wait for it, bounded).
        deadline = time.monotonic() + 60
        while True:
            with client.stream("GET", url) as again:
                if again.status_code == 200 or time.monotonic() > deadline:
                    break
            time.sleep(0.2)
        assert again.status_code == 200
        assert client.get("/missions/nope/events").status_code == 404
        assert client.get("/executions/nope/events").status_code == 404
        assert client.head(url).status_code == 200


def test_redis_carries_a_change_to_another_process(redis_url: str) -> None:
    """A notifier publishing on Redis wakes the waiters of another notifier (another API
    process): the wake-up comes from the message, not from a fallback poll."""
    channel = execution_channel("across")
    sender = RedisNotifier(redis_url, "sarplan-test-events")
    receiver = RedisNotifier(redis_url, "sarplan-test-events")
    probe = redis.Redis.from_url(redis_url)
    try:
        subscribed = probe.pubsub()
        subscribed.subscribe("sarplan:sarplan-test-events:events")
        while subscribed.get_message(timeout=1.0) is None:
            pass  # the subscription's confirmation

        async def waited() -> bool:
            waiter = asyncio.create_task(receiver.wait(channel, 60.0))
            while probe.pubsub_numsub("sarplan:sarplan-test-events:events")[0][1] < 3:
                await asyncio.sleep(0.05)  # both listeners and the probe are subscribed
            await asyncio.sleep(0.1)
            sender.publish(channel)
            return await waiter

        assert asyncio.run(waited()) is True
        message = subscribed.get_message(timeout=5.0)
        assert message is not None and message["data"] == channel.encode()
    finally:
        sender.close()
        receiver.close()
        probe.close()
