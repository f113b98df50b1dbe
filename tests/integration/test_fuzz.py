"""Fuzzed payloads on every stream and queryable of the catalogue, from a plain Zenoh session.

For each stream and queryable: random bytes, truncated msgpack, valid msgpack of the wrong shape,
the wrong kind, the wrong version, and the key's own message with one field at a time pushed
out of the bounds its schema declares (NaN, below the minimum, above the maximum, one past the
longest string, list or map; :mod:`tests.contract.mutations`). Every one of those payloads is
invalid: our own decoder rejects each, none is accepted. Then: no service crashed (same pids,
all alive), every query got an answer, and every subscriber counted exactly one rejection per
payload sent to the streams it subscribes to (so no legitimate message of the idle system was
rejected either). Seeded: the same run every time.
"""

from __future__ import annotations

import json
import random
from collections import Counter

import msgpack

from common import topics
from common.config import load_config
from common.messages.base import DecodeError, decode, encode
from common.messages.system import StatusRequest
from services.registry import service_class
from tests.harness import WaitTimeout
from tests.contract.examples import EXAMPLES
from tests.contract.mutations import mutations

SEED = 9
EXAMPLE = {type(m): m for m in EXAMPLES}


def _envelope(kind: str, v: int, data: object) -> bytes:
    return msgpack.packb({"kind": kind, "v": v, "src": "fuzz", "seq": 1, "ts_ns": 1, "corr": None, "data": data})


def payloads(model, rng: random.Random) -> dict[str, bytes]:
    """Named bad payloads for a stream or query carrying ``model``."""
    good = encode(EXAMPLE[model], src="fuzz", seq=1)
    data = EXAMPLE[model].model_dump(mode="python")
    other = next(m for m in EXAMPLES if type(m) is not model)
    out = {f"random{n}": rng.randbytes(n) for n in (1, 7, 64, 4096)}
    out.update({
        "truncated": good[: rng.randrange(1, len(good) - 1)],
        "wrong_shape_list": msgpack.packb([1, 2, 3]),
        "wrong_shape_int": msgpack.packb(42),
        "wrong_shape_dict": msgpack.packb({"kind": model.KIND}),
        "wrong_data_shape": _envelope(model.KIND, model.VERSION, [data]),
        "wrong_kind": encode(other, src="fuzz", seq=1),
        "wrong_version": _envelope(model.KIND, model.VERSION + 41, data),
    })
    for m in mutations(EXAMPLE[model]):
        out[m.name] = _envelope(model.KIND, model.VERSION, m.data)
    return out


def _rejected(model, raw: bytes) -> bool:
    try:
        decode(raw, expect=model)
    except DecodeError:
        return True
    return False


def _status(system, svc):
    return system.bus.query(topics.status_queryable(svc), system.robot, StatusRequest(), timeout=3)


def _subscribers() -> dict[str, set]:
    """The streams each service subscribes to under the test profile: its declared handlers and
    those its backends add when configured (the simulated sources listen to ``sim/*``)."""
    out = {}
    for name in topics.SERVICES:
        cls = service_class(name)
        svc = cls(load_config(cls.config_class, name, profile="test"))
        svc.configure()
        out[name] = set(cls._topic_handlers) | {t for t, _ in svc._extra_handlers}
    return out


def test_fuzzed_payloads_on_every_stream_and_queryable_are_rejected_and_counted(system_factory, capsys,
                                                                                tmp_path, monkeypatch) -> None:
    rng = random.Random(SEED)
    monkeypatch.setenv("BRIAN_COMMON__DATA_DIR", str(tmp_path / "configured"))
    subscribers = _subscribers()
    monkeypatch.delenv("BRIAN_COMMON__DATA_DIR")
    system = system_factory().start()
    session = system.bus.session
    pids = {s: system.supervisor.pid(s) for s in topics.SERVICES}
    before = {s: _status(system, s).counters.get("rejected", 0) for s in topics.SERVICES}
    expected = {s: 0 for s in topics.SERVICES}
    figures: dict[str, dict[str, int]] = {}

    accepted: list[tuple[str, str]] = []
    kinds: Counter[str] = Counter()
    resent: Counter[str] = Counter()
    for topic in topics.TOPICS:
        bad = payloads(topic.model, rng)
        kinds.update(name.split(":")[0] for name in bad)
        invalid = [p for p in bad.values() if _rejected(topic.model, p)]
        accepted += [(topic.stream, name) for name, p in bad.items() if not _rejected(topic.model, p)]
        figures[topic.key(system.robot)] = {"tried": len(bad), "invalid": len(invalid)}
        subs = [s for s in topics.SERVICES if topic in subscribers[s]]
        for name, raw in bad.items():
            session.put(topic.key(system.robot), raw)
            if topic.delivery.keep_latest and subs and _rejected(topic.model, raw):
                # A sensor inbox keeps only the newest sample, and the system's own samples on
                # the same key may replace ours before it is handled: wait for each one to be
                # counted, sending it again if it was replaced.
                assert len(subs) == 1, subs
                s = subs[0]
                want = before[s] + expected[s] + 1
                for attempt in range(1, 6):
                    try:
                        system.wait_for(lambda: _status(system, s).counters.get("rejected", 0) >= want, 3,
                                        f"{s} to count a bad {topic.stream} ({name})")
                        break
                    except WaitTimeout:
                        if attempt == 5:
                            raise
                        resent[topic.stream] += 1
                        session.put(topic.key(system.robot), raw)
                expected[s] += 1
        if not topic.delivery.keep_latest:
            for s in subs:
                expected[s] += len(invalid)

    unanswered = []
    for q in topics.QUERYABLES:
        bad = payloads(q.request, rng)
        kinds.update(name.split(":")[0] for name in bad)
        figures[q.key(system.robot)] = {"tried": len(bad), "invalid": sum(_rejected(q.request, p) for p in bad.values())}
        accepted += [(q.name, name) for name, p in bad.items() if not _rejected(q.request, p)]
        for name, raw in bad.items():
            replies = list(session.get(q.key(system.robot), payload=raw, timeout=5))
            if len(replies) != 1 or (replies[0].err is not None and replies[0].err.payload.to_bytes() == b"Timeout"):
                unanswered.append((q.key(system.robot), name))
            if _rejected(q.request, raw):
                expected[q.service] += 1
    assert unanswered == []
    assert accepted == [], "payloads our own decoder accepts: the schema lacks a bound"

    def all_counted():
        got = {s: _status(system, s).counters.get("rejected", 0) - before[s] for s in topics.SERVICES}
        return all(got[s] >= expected[s] for s in topics.SERVICES) and got

    got = system.wait_for(all_counted, 30, f"every service to count its rejections {expected}")
    assert got == expected, "a service rejected more than the fuzzed payloads: a legitimate message failed"
    assert {s: system.supervisor.pid(s) for s in topics.SERVICES} == pids, "a service restarted: it crashed"
    assert set(topics.SERVICES) <= system.alive
    by_reason = {}
    for s in topics.SERVICES:
        c = _status(system, s).counters
        by_reason[s] = {k.removeprefix("rejected."): v for k, v in sorted(c.items()) if k.startswith("rejected.")}
    with capsys.disabled():
        print("\nfuzz figures:", json.dumps({"per_key": figures, "rejected_counted": got, "expected": expected,
                                             "by_reason": by_reason, "tried_by_kind": kinds, "resent_replaced": resent,
                                             "tried": sum(f["tried"] for f in figures.values()),
                                             "accepted": len(accepted)}))
