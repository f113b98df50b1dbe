"""The service framework keeps going: a too-long error, a reply that cannot be built, a failing
chained handler, a late periodic timer, a stepped wall clock, a stop requested mid-operation."""

from __future__ import annotations

import logging
import threading
import time

from common.bus import Inbox, InboxItem, Request
from common.config import ServiceConfig, ZenohSettings
from common.messages.fields import MAX_TEXT_CHARS
from common.messages.system import Echo, ErrorReply
from common.service import Service, _chain


class _Query:
    """What a Zenoh query does, recorded."""

    key_expr = "brian/t/sim/q/x"

    def __init__(self) -> None:
        self.replies: list[tuple[str, object]] = []
        self.dropped = False

    def reply(self, key, payload, encoding=None) -> None:
        self.replies.append(("ok", payload))

    def reply_err(self, payload, encoding=None) -> None:
        self.replies.append(("err", payload))

    def drop(self) -> None:
        self.dropped = True


class _Bus:
    name = "t"

    def next_seq(self) -> int:
        return 1


def _request(want_json: bool = False) -> tuple[Request, _Query]:
    q = _Query()
    return Request("k", None, Echo(n=1), want_json, q, _Bus(), Echo), q  # type: ignore[arg-type]


def test_an_error_longer_than_a_reply_holds_is_cut_not_fatal() -> None:
    req, q = _request()
    req.error("invalid", "unknown state keys: " + "x" * (3 * MAX_TEXT_CHARS))
    (kind, payload), = q.replies
    assert kind == "err" and q.dropped
    from common.messages.base import decode
    _, err = decode(payload, expect=ErrorReply)  # type: ignore[arg-type]
    assert err.code == "invalid" and len(err.message) == MAX_TEXT_CHARS and err.message.endswith("…")


def test_a_reply_that_cannot_be_built_is_an_internal_error_not_silence() -> None:
    req, q = _request()
    req.reply(None)  # type: ignore[arg-type]  # a handler that returned nothing
    assert [k for k, _ in q.replies] == ["err"] and q.dropped
    req, q = _request(want_json=True)
    req.reply(Echo(n=1, body=b"\xff\xfe"))  # bytes that are no JSON text
    assert [k for k, _ in q.replies] == ["err"] and q.dropped


def test_the_second_of_two_chained_handlers_gets_the_message_when_the_first_fails() -> None:
    seen: list[str] = []

    def first(msg, env) -> None:
        raise RuntimeError("backend A failed")

    svc = Service(ServiceConfig(zenoh=ZenohSettings()))
    logging.disable(logging.CRITICAL)
    try:
        svc._safe(lambda: _chain(first, lambda m, e: seen.append(m))("msg", None))
    finally:
        logging.disable(logging.NOTSET)
    assert seen == ["msg"] and svc.counters["handler_errors"] == 1


def test_a_periodic_timer_that_overran_its_period_does_not_fire_twice_in_a_row(monkeypatch) -> None:
    clock = [100.0]
    monkeypatch.setattr(time, "monotonic", lambda: clock[0])
    svc = Service(ServiceConfig(zenoh=ZenohSettings()))
    fires: list[float] = []

    def tick() -> None:
        fires.append(clock[0])
    svc.every(0.1, tick)
    clock[0] = 100.35  # three and a half periods late (a slow run, a pause)
    svc._fire_timers()
    assert fires == [100.35]
    clock[0] = 100.45
    svc._fire_timers()
    assert fires == [100.35, 100.45]


def test_status_survives_a_wall_clock_step_after_start(monkeypatch) -> None:
    svc = Service(ServiceConfig(zenoh=ZenohSettings()))
    svc._started_ns = time.time_ns() + 5_000_000_000  # NTP stepped the clock back 5 s since
    status = svc._serve_status(None, None)  # type: ignore[arg-type]
    assert status.uptime_s >= 0


def test_a_stop_requested_while_the_inbox_lock_is_held_does_not_deadlock() -> None:
    # A signal handler runs on the loop thread, which may be inside the inbox's lock.
    svc = Service(ServiceConfig(zenoh=ZenohSettings()))
    done = threading.Event()

    def stop_while_locked() -> None:
        with svc._inbox._lock:
            svc.request_stop()
        done.set()
    t = threading.Thread(target=stop_while_locked, daemon=True)
    t.start()
    assert done.wait(5), "request_stop blocked on the inbox lock"
    assert svc._inbox.get(timeout=0) is None and svc._inbox.pending == 0  # a wake is no item


def test_a_wake_is_not_an_item_and_leaves_the_count_alone() -> None:
    inbox = Inbox()
    inbox.put(InboxItem("call", "", fn=lambda: None))
    inbox.wake()
    assert inbox.pending == 1
    assert inbox.get(timeout=0) is not None
    inbox.settle()
    assert inbox.get(timeout=0) is None and inbox.pending == 0


def test_a_status_with_more_notes_and_counters_than_it_holds_is_summarised_not_refused() -> None:
    from common.messages.system import MAX_COUNTERS, MAX_NOTES

    class Busy(Service):
        name = "sim"

        def status_notes(self) -> list[str]:
            return [f"robot r{i}: vision is gone" for i in range(150)] + ["x" * 10_000]

    svc = Busy(ServiceConfig(zenoh=ZenohSettings()))
    for i in range(MAX_COUNTERS + 10):
        svc.counters[f"received.k{i}"] += 1
    st = svc._serve_status(None, None)  # type: ignore[arg-type]
    assert len(st.notes) == MAX_NOTES and st.notes[-1] == "... and 52 more notes"
    assert len(st.counters) == MAX_COUNTERS and st.counters["counters_not_shown"] == 11


def test_a_handler_that_keeps_failing_is_counted_every_time_but_logged_a_few_times(caplog) -> None:
    svc = Service(ServiceConfig(zenoh=ZenohSettings()))

    def tick() -> None:
        raise RuntimeError("the sensor library fell over")

    with caplog.at_level(logging.ERROR, logger="common.service"):
        for _ in range(2500):
            svc._safe(tick)
    assert svc.counters["handler_errors"] == 2500
    logged = [r for r in caplog.records if "handler tick failed" in r.getMessage()]
    assert len(logged) == 20 + 2  # the first 20, then the 1000th and the 2000th
    assert logged[-1].getMessage().endswith("(2000 so far)") and logged[0].exc_info is not None
