"""The multi-process test harness: real services as real processes on loopback Zenoh.

``System`` launches services through the same supervisor ``brian up`` uses, on free ports,
waits on their liveliness tokens, records every message on the streams a test asks for, and
lets the test wait on predicates over what was recorded, always with a bounded timeout.
"""

from __future__ import annotations

import threading
import time
from collections import defaultdict
from collections.abc import Callable, Iterable
from pathlib import Path
from typing import Any

from common import topics
from common.bus import Inbox, QueryError, ZenohBus
from common.config import NetworkSettings
from common.messages.base import DecodeError, Envelope, Message, decode
from common.messages.deliberation import GameRequest
from common.topics import SERVICES, Topic, liveliness_pattern, parse_liveliness_key
from services.cli.ports import free_base_port
from services.cli.supervisor import Supervisor

ROBOT = "test"
DEFAULT_TIMEOUT = 20.0


class WaitTimeout(AssertionError):
    """A predicate did not become true in time."""


def wait_on(cond: threading.Condition, predicate: Callable[[], Any], timeout: float, what: str = "",
            check: Callable[[], None] | None = None) -> Any:
    """Wait until ``predicate()`` is truthy, re-checked whenever ``cond`` is notified; return its value.

    ``check`` runs between waits and may raise (e.g. the process being waited on has died).

    Raises:
        WaitTimeout: after ``timeout`` seconds.
    """
    deadline = time.monotonic() + timeout
    with cond:
        while True:
            value = predicate()
            if value:
                return value
            left = deadline - time.monotonic()
            if left <= 0:
                raise WaitTimeout(f"timed out after {timeout} s waiting for {what or predicate}")
            if check is not None:
                check()
            cond.wait(min(left, 0.25))


class System:
    """A set of running services plus a recording tool session on the same bus."""

    def __init__(self, tmp: Path, services: Iterable[str] = SERVICES, env: dict[str, str] | None = None,
                 robot: str = ROBOT, restart: bool = False) -> None:
        """Args:
        tmp: A scratch folder for logs and data.
        services: Which services to run.
        env: Extra ``BRIAN_*`` overrides for every service.
        robot: The robot id.
        restart: The supervisor restarts services that die (as ``brian up`` does).
        """
        self.tmp = tmp
        self.services = list(services)
        self.robot = robot
        self.port = free_base_port()
        self.network = NetworkSettings(base_port=self.port)
        self.env = {
            "BRIAN_PROFILE": "test",
            "BRIAN_NETWORK__BASE_PORT": str(self.port),
            "BRIAN_COMMON__ROBOT": robot,
            "BRIAN_COMMON__DATA_DIR": str(tmp / "data"),
            **(env or {}),
        }
        self.supervisor = Supervisor(self.services, env=self.env, log_dir=tmp / "logs", restart=restart,
                                     max_restarts=50)
        self.bus = ZenohBus("test-harness", self.network.for_tool())
        self._inbox = Inbox()
        self._cond = threading.Condition()
        self.records: dict[str, list[tuple[Envelope, Message]]] = defaultdict(list)
        self.rejected: list[tuple[str, str]] = []
        self.alive: set[str] = set()
        self._drain: threading.Thread | None = None
        self._stop = threading.Event()
        self.exit_codes: dict[str, int | None] = {}

    # -- lifecycle ---------------------------------------------------------------------------
    def start(self, record: Iterable[Topic] = (), timeout: float = 30.0) -> System:
        """Open the tool session, start the services, wait until all are alive."""
        self.bus.open()
        self.bus.watch_liveliness(liveliness_pattern(self.robot), self._inbox)
        for topic in record:
            self.bus.subscribe(topic, self.robot, self._inbox)
        self._drain = threading.Thread(target=self._drain_loop, name="harness-drain", daemon=True)
        self._drain.start()
        self.supervisor.start()
        self.wait_for(lambda: set(self.services) <= self.alive, timeout, f"services alive: {self.services}")
        return self

    def stop(self) -> dict[str, int | None]:
        """Stop the services (SIGTERM), close the session; return exit codes."""
        self.exit_codes = self.supervisor.stop()
        self._stop.set()
        self._inbox.wake()
        if self._drain is not None:
            self._drain.join(timeout=5)
        self.bus.close()
        return self.exit_codes

    def logs(self, service: str) -> str:
        """The log output of ``service`` so far."""
        path = self.tmp / "logs" / f"{service}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def game_over(self) -> bool:
        """Whether deliberation's ``game`` queryable says no game is running (False while it cannot
        answer, as when it is restarting). Asked, not read from ``ended`` events: this session
        listens nowhere, so it misses what a restarted service publishes before it reconnects."""
        try:
            return not self.bus.query(topics.DELIB_GAME_Q, self.robot, GameRequest(op="state"), timeout=2).active
        except QueryError:
            return False

    def account(self, tail_lines: int = 40, last_messages: int = 8) -> str:
        """What this system saw, for a failed test's report: the services alive, every recorded
        topic (its count and last few messages), every rejected payload, each log's tail."""
        with self._cond:
            alive = sorted(self.alive)
            records = {k: [m for _, m in v] for k, v in self.records.items()}
            rejected = list(self.rejected)
        lines = [f"== system in {self.tmp} (robot {self.robot}, base port {self.port}); alive: {alive}"]
        for key, msgs in sorted(records.items()):
            lines.append(f"-- {key}: {len(msgs)} recorded; the last {min(len(msgs), last_messages)}:")
            lines += [f"   {m!r}"[:400] for m in msgs[-last_messages:]]
        lines.append(f"-- rejected payloads: {len(rejected)}")
        lines += [f"   {key}: {why}"[:400] for key, why in rejected[-last_messages:]]
        for service in self.services:
            text = self.logs(service).splitlines()
            lines.append(f"-- {service}.log, the last {min(len(text), tail_lines)} of {len(text)} lines:")
            lines += [f"   {line}"[:600] for line in text[-tail_lines:]]
        return "\n".join(lines)

    # -- recording ---------------------------------------------------------------------------
    def _drain_loop(self) -> None:
        while not self._stop.is_set():
            item = self._inbox.get(timeout=0.5)
            if item is None or item.kind == "call":
                continue
            with self._cond:
                if item.kind == "liveliness":
                    parsed = parse_liveliness_key(item.key)
                    if parsed and parsed[0] == self.robot:
                        (self.alive.add if item.alive else self.alive.discard)(parsed[1])
                else:
                    try:
                        env, msg = decode(item.payload)
                        self.records[item.key].append((env, msg))
                    except DecodeError as exc:
                        self.rejected.append((item.key, str(exc)))
                self._cond.notify_all()

    def messages(self, topic: Topic) -> list[Message]:
        """Every message recorded on ``topic`` so far, in arrival order."""
        with self._cond:
            return [m for _, m in self.records[topic.key(self.robot)]]

    def wait_for(self, predicate: Callable[[], Any], timeout: float = DEFAULT_TIMEOUT, what: str = "") -> Any:
        """Wait until ``predicate()`` is truthy (re-checked on every recorded message); return it."""
        return wait_on(self._cond, predicate, timeout, what)

    def wait_message(self, topic: Topic, match: Callable[[Any], bool] = lambda m: True,
                     timeout: float = DEFAULT_TIMEOUT) -> Any:
        """Wait for a message on ``topic`` satisfying ``match``; return the first such."""
        def found() -> Any:
            return next((m for m in self.messages(topic) if match(m)), None)

        return self.wait_for(found, timeout, f"a matching message on {topic.key(self.robot)}")
