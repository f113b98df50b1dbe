"""A tool session that reports what it sees as JSON lines: run inside a network namespace.

``python -m tests.harness.observer TOPIC...`` (catalogue names such as ``DELIB_GAME``) opens a
session presenting the ``operator`` certificate (it starts games and exports people's data,
which the ACL allows only the operator) from the profile and environment (``BRIAN_*``), and
writes one JSON object per line on stdout:

* ``{"ev": "alive", "t": ..., "service": ..., "alive": true|false}`` on every liveliness change;
* ``{"ev": "msg", "t": ..., "delay_s": ..., "key": "<service>/<stream>", "data": {...}}`` for
  every message on the recorded topics (``delay_s``: from its envelope's ``ts_ns`` to arrival);
* ``{"ev": "reply", "id": ..., "data": {...}}`` or ``{"ev": "reply", "id": ..., "error": ...}``
  answering a request read from stdin, one JSON object per line:
  ``{"id": 1, "ask": "game"|"users"|"status", "service": ..., "request": {...}}``.

``t`` is ``time.monotonic()``, the same clock in every namespace of a host, so the test that reads
these lines can time what it did against what was seen. End of stdin closes the session.
"""

from __future__ import annotations

import json
import os
import sys
import threading
import time
from typing import Any

from common import topics
from common.bus import Inbox, QueryError, ZenohBus
from common.config import ServiceConfig, load_config
from common.messages.base import DecodeError, decode
from common.messages.deliberation import GameRequest, UsersRequest
from common.messages.system import StatusRequest
from common.security import OPERATOR

_ASK = {"game": (topics.DELIB_GAME_Q, GameRequest), "users": (topics.DELIB_USERS_Q, UsersRequest)}


class _Out:
    """Serialises lines from the two threads that write them."""

    def __init__(self) -> None:
        self._lock = threading.Lock()

    def write(self, obj: dict[str, Any]) -> None:
        line = json.dumps(obj)
        with self._lock:
            sys.stdout.write(line + "\n")
            sys.stdout.flush()


def _answer(bus: ZenohBus, robot: str, ask: dict[str, Any]) -> dict[str, Any]:
    if ask["ask"] == "status":
        queryable, request = topics.status_queryable(ask["service"]), StatusRequest()
    else:
        queryable, model = _ASK[ask["ask"]]
        request = model(**ask.get("request", {}))
    try:
        reply = bus.query(queryable, robot, request, timeout=float(ask.get("timeout", 3.0)))
    except QueryError as exc:
        return {"error": exc.code, "message": str(exc)}
    return {"data": reply.model_dump(mode="json")}


def _requests(bus: ZenohBus, robot: str, out: _Out, done: threading.Event) -> None:
    for line in sys.stdin:
        if not line.strip():
            continue
        ask = json.loads(line)
        out.write({"ev": "reply", "id": ask["id"], "t": time.monotonic(), **_answer(bus, robot, ask)})
    done.set()


def main(names: list[str]) -> int:
    """Observe until stdin closes; return an exit code."""
    net = load_config(ServiceConfig, "tool").network
    robot = os.environ["BRIAN_COMMON__ROBOT"]
    out, inbox, done = _Out(), Inbox(), threading.Event()
    with ZenohBus("observer", net.for_tool(OPERATOR)) as bus:
        bus.watch_liveliness(topics.liveliness_pattern(robot), inbox)
        for name in names:
            bus.subscribe(getattr(topics, name), robot, inbox)
        out.write({"ev": "ready", "t": time.monotonic()})
        threading.Thread(target=_requests, args=(bus, robot, out, done), daemon=True).start()
        while not done.is_set():
            item = inbox.get(timeout=0.2)
            if item is None or item.kind == "call":
                continue
            now = time.monotonic()
            if item.kind == "liveliness":
                parsed = topics.parse_liveliness_key(item.key)
                if parsed and parsed[0] == robot:
                    out.write({"ev": "alive", "t": now, "service": parsed[1], "alive": item.alive})
                continue
            try:
                env, msg = decode(item.payload)
            except DecodeError as exc:
                out.write({"ev": "rejected", "t": now, "key": item.key, "error": str(exc)})
                continue
            out.write({"ev": "msg", "t": now, "delay_s": round(time.time() - env.ts_ns / 1e9, 4),
                       "key": item.key.split("/", 2)[2], "data": msg.model_dump(mode="json")})
    return 0


if __name__ == "__main__":
    sys.exit(main(sys.argv[1:]))
