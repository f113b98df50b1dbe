"""Losing a sensor service mid-game, and bad input on every kind of endpoint."""

from __future__ import annotations

import os
import signal

import msgpack
import pytest

from common import topics
from common.bus import QueryError
from common.messages.base import encode
from common.messages.deliberation import GameRequest
from common.messages.system import Echo, StatusRequest
from common.messages.vision import CardEvent


def status(system, service: str):
    return system.bus.query(topics.status_queryable(service), system.robot, StatusRequest())


def test_killing_a_sensor_service_mid_game_leaves_the_rest_running_and_deliberation_says_so(system_factory) -> None:
    system = system_factory().start(record=(topics.VISION_EVENTS, topics.DELIB_GAME, topics.DELIB_DECISION))
    system.bus.query(topics.DELIB_GAME_Q, system.robot, GameRequest(op="start", user_id="carol"))
    system.wait_for(lambda: len(system.messages(topics.VISION_EVENTS)) >= 4, 30, "the game under way")

    os.kill(system.supervisor.pid("physio"), signal.SIGKILL)
    system.wait_for(lambda: "physio" not in system.alive, 15, "physio's liveliness to go")

    st = system.wait_for(
        lambda: (s := status(system, "deliberation")) and not s.peers_alive.get("physio") and s, 10,
        "deliberation to notice physio is gone",
    )
    assert "physio is gone" in st.notes
    assert any("performance only" in n for n in st.notes)
    assert {"vision", "speech", "deliberation", "actuation", "sim"} <= system.alive

    ended = system.wait_message(topics.DELIB_GAME, lambda m: m.event == "ended", timeout=90)
    assert ended.reason == "all pairs found"
    codes = system.stop()
    assert codes["physio"] == -signal.SIGKILL
    assert all(c == 0 for n, c in codes.items() if n != "physio"), codes


def _envelope(kind: str, v: int, data: object) -> bytes:
    return msgpack.packb({"kind": kind, "v": v, "src": "fuzz", "seq": 1, "ts_ns": 1, "corr": None, "data": data})


BAD_PAYLOADS = {
    "malformed": b"\xc1\xff\x00garbage",
    "not_envelope": msgpack.packb([1, 2, 3]),
    "truncated": encode(Echo(n=1, body=b"x" * 100), src="fuzz", seq=1)[:-7],
    "wrong_kind": encode(Echo(n=1), src="fuzz", seq=1),
    "unsupported_version": _envelope("vision.card_event", 99, {}),
    "invalid": _envelope(CardEvent.KIND, CardEvent.VERSION, {"event": "card_flipped_up", "cells": [99], "confidence": float("nan"),
                                                             "board": [], "frame_ns": 1}),
}


def test_bad_messages_are_rejected_and_counted_while_every_service_keeps_running(system_factory) -> None:
    system = system_factory(services=["deliberation", "actuation"]).start()
    key = topics.VISION_EVENTS.key(system.robot)
    for payload in BAD_PAYLOADS.values():
        system.bus.session.put(key, payload)
    system.bus.session.put(topics.DELIB_BEHAVIOUR.key(system.robot), b"\x93\x01\x02")

    def counted():
        c = status(system, "deliberation").counters
        return c.get("rejected", 0) >= len(BAD_PAYLOADS) and c

    counters = system.wait_for(counted, 10, "deliberation to count every bad message")
    assert counters["rejected.malformed"] >= 2  # garbage and the truncated envelope
    for reason in ("not_envelope", "wrong_kind", "unsupported_version", "invalid"):
        assert counters[f"rejected.{reason}"] >= 1, reason
    system.wait_for(lambda: status(system, "actuation").counters.get("rejected", 0) >= 1, 10, "actuation counts")
    assert "rejected message" in system.logs("deliberation")
    assert system.alive >= {"deliberation", "actuation"}


BAD_QUERIES = {
    "malformed": BAD_PAYLOADS["malformed"],
    "not_envelope": BAD_PAYLOADS["not_envelope"],
    "truncated": encode(GameRequest(op="start", user_id="x" * 40), src="fuzz", seq=1)[:-9],
    "wrong_kind": BAD_PAYLOADS["wrong_kind"],
    "unsupported_version": _envelope("deliberation.game_request", 7, {"op": "start"}),
    "invalid": _envelope("deliberation.game_request", 1, {"op": "explode"}),
}
EXPECTED_CODE = {"truncated": "malformed"}


def test_every_bad_query_gets_an_error_reply_never_silence(system_factory) -> None:
    system = system_factory(services=["deliberation"]).start()
    key = topics.DELIB_GAME_Q.key(system.robot)
    for name, payload in BAD_QUERIES.items():
        replies = list(system.bus.session.get(key, payload=payload, timeout=5))
        assert len(replies) == 1 and replies[0].ok is None, name
        err = msgpack.unpackb(replies[0].err.payload.to_bytes())
        assert err["kind"] == "system.error" and err["data"]["code"] == EXPECTED_CODE.get(name, name), name
    # the service still answers well-formed queries, and counted every bad one
    assert system.bus.query(topics.DELIB_GAME_Q, system.robot, GameRequest(op="state")).ok
    assert status(system, "deliberation").counters["rejected"] == len(BAD_QUERIES)


def test_a_query_to_a_missing_service_fails_fast_with_no_reply(system_factory) -> None:
    system = system_factory(services=["actuation"]).start()
    with pytest.raises(QueryError) as exc:
        system.bus.query(topics.DELIB_GAME_Q, system.robot, GameRequest(op="state"), timeout=2)
    assert exc.value.code in ("no_reply", "timeout")


def test_a_card_event_with_out_of_range_values_is_invalid() -> None:
    with pytest.raises(ValueError):
        CardEvent(event="card_flipped_up", cells=[1], confidence=1.5, board=[], frame_ns=1)
