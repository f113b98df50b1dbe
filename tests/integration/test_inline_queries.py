"""Queryables answered inline (on Zenoh's callback thread) keep handlers one at a time.

A service runs in this process on loopback Zenoh, its loop on a thread of its own; a client
session queries it. An inline query is answered on the callback thread while the loop is idle,
is queued to the loop while anything else is being handled, and never runs at the same time
as another handler, a timer or a queued query.
"""

from __future__ import annotations

import threading
import time
from collections.abc import Iterator

import pytest

from common import topics
from common.bus import QueryError, ZenohBus
from common.config import CommonSettings, NetworkSettings, ServiceConfig
from common.messages.base import Envelope
from common.messages.deliberation import Decision
from common.messages.system import Echo
from common.service import Service, on, serve
from common.topics import Queryable, echo_queryable
from services.cli.ports import free_base_port
from tests.harness import wait_on

HOST = "127.0.0.1"
ROBOT = "test"
QUEUED = Queryable("sim", "echo_queued", Echo, Echo, "echo, answered on the loop thread")
TIMEOUT = 10.0


class Probe(Service):
    """Records overlapping handlers; answers ``echo`` inline and ``echo_queued`` on the loop."""

    name = "sim"

    def configure(self) -> None:
        self.busy = 0
        self.overlaps = 0
        self.handled = 0
        self.threads: set[str] = set()
        self.cond = threading.Condition()
        self.holding = threading.Event()
        self.release = threading.Event()

    def _enter(self) -> None:
        self.busy += 1
        if self.busy > 1:
            self.overlaps += 1
        self.threads.add(threading.current_thread().name)
        time.sleep(0)  # not a wait: gives up the GIL, so that an overlapping handler would get in here
        self.busy -= 1
        with self.cond:
            self.handled += 1
            self.cond.notify_all()

    def _serve_echo(self, req: Echo, env: Envelope | None) -> Echo:
        self._enter()
        return req

    _serve_echo.__brian_inline__ = True  # type: ignore[attr-defined]

    @serve(QUEUED)
    def echo_queued(self, req: Echo, env: Envelope | None) -> Echo:
        self._enter()
        return req

    @on(topics.DELIB_DECISION)
    def decided(self, msg: Decision, env: Envelope) -> None:
        if msg.trigger == "hold":  # a long handler: holds the loop until the test lets go
            self.holding.set()
            assert self.release.wait(TIMEOUT)
        self._enter()


@pytest.fixture
def running() -> Iterator[tuple[Probe, ZenohBus]]:
    base = free_base_port(HOST)
    net = NetworkSettings(host=HOST, base_port=base)
    svc = Probe(ServiceConfig(common=CommonSettings(robot=ROBOT, log_level="WARNING"), network=net))
    loop = threading.Thread(target=lambda: svc.run(install_signals=False), name="loop", daemon=True)
    loop.start()
    with ZenohBus("deliberation", net.for_service("deliberation")) as bus:
        def ready() -> bool:
            try:
                bus.query(echo_queryable("sim"), ROBOT, Echo(n=0), timeout=0.5)
            except QueryError:
                return False
            return True

        wait_on(threading.Condition(), ready, TIMEOUT, "the probe service's echo")
        yield svc, bus
    svc.request_stop()
    loop.join(TIMEOUT)
    assert not loop.is_alive()


def test_an_idle_service_answers_an_inline_query_on_the_callback_thread(running) -> None:
    svc, bus = running
    before = svc.counters["queries_inline"]
    assert bus.query(echo_queryable("sim"), ROBOT, Echo(n=7)).n == 7
    assert bus.query(QUEUED, ROBOT, Echo(n=8)).n == 8
    assert svc.counters["queries_inline"] == before + 1  # the queued one went through the loop


def _decision(trigger: str) -> Decision:
    return Decision(game_id="g", interaction=1, trigger=trigger, behaviour="encourage", emotion="neutral",
                    user_state="neutral", policy="p")


def test_an_inline_query_waits_for_the_handler_in_progress(running) -> None:
    svc, bus = running
    before = svc.counters["queries_inline"]
    bus.publisher(topics.DELIB_DECISION, ROBOT).put(_decision("hold"))
    assert svc.holding.wait(TIMEOUT)
    answers: list[int] = []
    asker = threading.Thread(target=lambda: answers.append(bus.query(echo_queryable("sim"), ROBOT,
                                                                      Echo(n=5), timeout=TIMEOUT).n))
    asker.start()
    try:
        wait_on(threading.Condition(), lambda: len(svc._inbox) == 1, TIMEOUT, "the query to be queued")
        assert answers == []  # not answered while a handler holds the service
    finally:
        svc.release.set()
    asker.join(TIMEOUT)
    assert answers == [5]
    assert svc.counters["queries_inline"] == before


def test_inline_and_loop_handlers_never_overlap(running) -> None:
    svc, bus = running
    pub = bus.publisher(topics.DELIB_DECISION, ROBOT)
    decision = _decision("t")
    n = 300
    errors: list[BaseException] = []

    def ask(queryable: Queryable) -> None:
        try:
            for i in range(n):
                assert bus.query(queryable, ROBOT, Echo(n=i), timeout=TIMEOUT).n == i
        except BaseException as exc:  # noqa: BLE001 - reported by the test thread
            errors.append(exc)

    start = svc.handled
    askers = [threading.Thread(target=ask, args=(q,)) for q in (echo_queryable("sim"), echo_queryable("sim"), QUEUED)]
    for t in askers:
        t.start()
    for _ in range(n):
        pub.put(decision)
    for t in askers:
        t.join(TIMEOUT * 3)
    assert not errors, errors
    wait_on(svc.cond, lambda: svc.handled >= start + 4 * n, TIMEOUT, "every query and sample handled")
    assert svc.overlaps == 0
    assert svc.counters["queries_inline"] > 0  # some were answered inline ...
    assert "loop" in svc.threads and len(svc.threads) > 1  # ... and some on the loop


def test_an_inline_query_never_overtakes_what_arrived_before_it() -> None:
    """Samples already in the inbox are handled before a later inline query is answered."""
    base = free_base_port(HOST)
    net = NetworkSettings(host=HOST, base_port=base)
    svc = Probe(ServiceConfig(common=CommonSettings(robot=ROBOT, log_level="WARNING"), network=net))
    svc.start()  # the loop is driven by hand below: nothing is handled until then
    try:
        with ZenohBus("deliberation", net.for_service("deliberation")) as bus:
            pub = bus.publisher(topics.DELIB_DECISION, ROBOT)
            samples = 0
            wait_on(threading.Condition(), lambda: svc._inbox.pending > 0 or pub.put(_decision("t")),
                    TIMEOUT, "the service to hear the publisher")
            for _ in range(19):
                pub.put(_decision("t"))
            wait_on(threading.Condition(), lambda: len(svc._inbox) >= 20, TIMEOUT, "20 samples queued")
            samples = len(svc._inbox)
            answers: list[int] = []
            asker = threading.Thread(target=lambda: answers.append(
                bus.query(echo_queryable("sim"), ROBOT, Echo(n=svc.handled), timeout=TIMEOUT).n))
            asker.start()
            wait_on(threading.Condition(), lambda: answers or len(svc._inbox) == samples + 1, TIMEOUT,
                    "the query to be answered or queued")
            assert answers == []  # queued behind the samples, not answered ahead of them
            while asker.is_alive():
                svc.run_once(0.1)
            asker.join(TIMEOUT)
            assert svc.handled == samples + 1  # every sample, then the query
            assert svc.counters[f"received.{topics.DELIB_DECISION.stream}"] == samples
            assert svc.counters["queries_inline"] == 0
    finally:
        svc.stop()
