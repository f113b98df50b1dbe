"""Bus benchmark: our Zenoh bus layer against bare zenoh-python, in one run, on loopback.

Run ``python -m benchmarks.bus`` (``--quick`` for a smoke run). Measured, with ~200-byte
msgpack messages (envelope included), between this process and child processes:

1. Query round trip: ``ZenohBus.query(echo_queryable("sim"), ...)`` to the ``echo`` queryable
   of a real :class:`~common.service.Service` in a child process (mesh layout, free ports),
   which answers it inline (on the callback thread, the loop being idle); and the same to
   ``echo_queued``, an ordinary queryable answered on the service's loop thread.
2. The same with bare zenoh-python: ``session.get`` to a plain queryable in another child that
   answers the same msgpack bytes. Three server forms: a callback queryable replying in the
   callback, a channel queryable iterated by a thread (both idiomatic; the faster is the
   baseline), and, for information only, a direct (``indirect=False``) callback.
3. ``overhead_ratio`` = ours p50 / baseline p50. Rounds are interleaved (ours, raw, ...) with
   the order rotated every round, and p50 is the median of the per-round medians.
4. Pub/sub ping-pong through the bus (parent publishes ``deliberation/decision``; the child
   service answers on ``sim/acts``), and a one-way BLOCK burst counted by the receiving
   service; both also against bare zenoh-python.

The last line printed is one JSON object with every figure. Children are always ended
(SIGTERM, then SIGKILL), multicast scouting is off and everything is on 127.0.0.1.
"""

from __future__ import annotations

import argparse
import json
import os
import signal
import statistics
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import asdict, dataclass
from typing import Any

import msgpack
import zenoh

from benchmarks._util import (
    Children,
    machine_info,
    start_watchdog,
    stop_on_stdin_eof,
    summarize_rounds,
    wait_until,
)
from common import topics
from common.bus import Inbox, Publisher, QueryError, ZenohBus
from common.config import CommonSettings, NetworkSettings, ServiceConfig
from common.messages.base import Envelope, decode, encode
from common.messages.deliberation import Decision
from common.messages.sim import PersonAct
from common.messages.system import Echo, StatusRequest
from common.service import Service, on, serve
from common.topics import Queryable, echo_queryable, status_queryable

MODULE = "benchmarks.bus"
ROBOT = "bench"
HOST = "127.0.0.1"
BAR = 1.5
"""overhead_ratio must stay below this."""

ECHO_BODY = b"x" * 100  # Echo(n, body) in its envelope: ~200 B
PONG_TEXT = "y" * 62  # PersonAct(text=...) in its envelope: ~200 B
QUERY_TIMEOUT_S = 2.0
PONG_TIMEOUT_S = 2.0
BURST_TIMEOUT_S = 20.0
READY_TIMEOUT_S = 20.0

ECHO_QUEUED = Queryable("sim", "echo_queued", Echo, Echo, "echo, answered on the loop thread (not inline)")
"""The benchmark service's second echo: like the framework's, but queued to the loop thread."""

RAW_PREFIX = "benchraw"
RAW_QUERY_FORMS = ("callback", "channel", "direct")
"""Bare-zenoh queryable forms: callback and channel are idiomatic; direct is informational."""
RAW_PUBSUB_FORMS = ("callback", "channel")
MSGPACK = zenoh.Encoding("application/msgpack")
EVENT_QOS = {
    # what the bus gives topics.EVENT streams (deliberation/decision, sim/acts)
    "congestion_control": zenoh.CongestionControl.BLOCK,
    "priority": zenoh.Priority.INTERACTIVE_HIGH,
    "express": False,
}


@dataclass(frozen=True)
class Plan:
    """How much to measure."""

    rounds: int = 10
    queries: int = 500
    warmup: int = 300
    pings: int = 500
    burst: int = 20000
    burst_rounds: int = 3
    budget_s: float = 150.0
    """Hard stop (watchdog) for the whole run; a normal run takes 20-30 s."""

    @classmethod
    def quick(cls) -> Plan:
        return cls(rounds=3, queries=200, warmup=50, pings=200, burst=3000, burst_rounds=1, budget_s=60.0)


def _now_ns() -> int:
    return time.perf_counter_ns()


# ================================================================================================
# Children
# ================================================================================================
class BenchSim(Service):
    """The benchmark's service, named ``sim`` so it may publish ``sim/acts``.

    It serves ``echo`` and ``status`` like every service. On ``deliberation/decision`` it answers
    a ping (``corr`` ``p:<i>``) with a ``PersonAct`` carrying the same ``corr``, and counts a
    burst (``corr`` ``b:<round>:<n>``), publishing ``done:<round>`` once all ``n`` have arrived.
    """

    name = "sim"
    outputs = (topics.SIM_ACTS,)

    def configure(self) -> None:
        self._bursts: Counter[str] = Counter()

    @serve(ECHO_QUEUED)
    def echo_queued(self, req: Echo, env: Envelope | None) -> Echo:
        """``echo`` without ``inline``: every query takes the hop to the loop thread."""
        return req

    @on(topics.DELIB_DECISION)
    def decided(self, msg: Decision, env: Envelope) -> None:
        corr = env.corr or ""
        if corr.startswith("p:"):
            self.publish(topics.SIM_ACTS, PersonAct(t_ns=env.ts_ns, act="say", text=PONG_TEXT), corr=corr)
        elif corr.startswith("b:"):
            _, rid, n = corr.split(":")
            self._bursts[rid] += 1
            if self._bursts[rid] == int(n):
                count = self._bursts.pop(rid)
                done = PersonAct(t_ns=env.ts_ns, act="say", intent="done", slots={"count": count})
                self.publish(topics.SIM_ACTS, done, corr=f"done:{rid}")


def bench_config(base_port: int) -> ServiceConfig:
    """Config for the benchmark mesh: robot ``bench`` on loopback from ``base_port``."""
    return ServiceConfig(
        common=CommonSettings(robot=ROBOT, log_level="WARNING"),
        network=NetworkSettings(host=HOST, base_port=base_port),
    )


def child_ours(base_port: int) -> int:
    """Child process: run :class:`BenchSim` until SIGTERM (or the parent goes away)."""
    import logging

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s bench-sim %(levelname)s %(message)s")
    svc = BenchSim(bench_config(base_port))
    stop_on_stdin_eof(svc.request_stop)
    return svc.run()


def raw_config(listen: list[str] | None = None, connect: list[str] | None = None) -> zenoh.Config:
    """A plain zenoh peer config, as an application without our layer would write it."""
    c = zenoh.Config()
    c.insert_json5("mode", json.dumps("peer"))
    c.insert_json5("listen/endpoints", json.dumps(listen or []))
    c.insert_json5("connect/endpoints", json.dumps(connect or []))
    c.insert_json5("scouting/multicast/enabled", "false")
    c.insert_json5("transport/link/tx/lease", json.dumps(3000))  # same lease as our services
    return c


def raw_key(*parts: str) -> str:
    return "/".join((RAW_PREFIX, *parts))


def child_raw(port: int) -> int:
    """Child process: bare zenoh-python servers for every raw form, until SIGTERM."""
    stop = threading.Event()
    for sig in (signal.SIGINT, signal.SIGTERM):
        signal.signal(sig, lambda *_: stop.set())
    stop_on_stdin_eof(stop.set)

    def echo(query: zenoh.Query) -> None:
        with query:  # finalizes the query when done
            query.reply(query.key_expr, query.payload if query.payload is not None else b"", encoding=MSGPACK)

    workers: list[threading.Thread] = []

    def worker(handler: Any, fn: Callable[[Any], None]) -> None:
        t = threading.Thread(target=lambda: [fn(x) for x in handler], daemon=True)  # ends when the session closes
        t.start()
        workers.append(t)

    with zenoh.open(raw_config(listen=[f"tcp/{HOST}:{port}"])) as s:
        s.declare_queryable(raw_key("q", "callback"), echo, complete=True)
        s.declare_queryable(raw_key("q", "direct"), zenoh.handlers.Callback(echo, indirect=False), complete=True)
        worker(s.declare_queryable(raw_key("q", "channel"), complete=True), echo)

        for form in RAW_PUBSUB_FORMS:
            pong = s.declare_publisher(raw_key(form, "pong"), encoding=MSGPACK, **EVENT_QOS)
            done = s.declare_publisher(raw_key(form, "done"), encoding=MSGPACK, **EVENT_QOS)
            counts: Counter[str] = Counter()

            def on_ping(sample: zenoh.Sample, pong: zenoh.Publisher = pong) -> None:
                pong.put(sample.payload)  # answer the same bytes

            def on_burst(sample: zenoh.Sample, done: zenoh.Publisher = done, counts: Counter[str] = counts) -> None:
                d = msgpack.unpackb(sample.payload.to_bytes())  # a receiver reads what it gets
                _, rid, n = d["corr"].split(":")
                counts[rid] += 1
                if counts[rid] == int(n):
                    done.put(msgpack.packb({"corr": f"done:{rid}", "count": counts.pop(rid)}))

            if form == "callback":
                s.declare_subscriber(raw_key(form, "ping"), on_ping)
                s.declare_subscriber(raw_key(form, "burst"), on_burst)
            else:
                worker(s.declare_subscriber(raw_key(form, "ping")), on_ping)
                worker(s.declare_subscriber(raw_key(form, "burst")), on_burst)
        stop.wait()
        t_close = time.monotonic()
    if time.monotonic() - t_close > 2.0:
        print(f"bench raw child: closing the session took {time.monotonic() - t_close:.1f} s", file=sys.stderr)
    # Let the channel threads leave Zenoh before the interpreter finalizes: a daemon thread coming
    # back from Rust during finalization is ended by pthread_exit, which aborts the process
    # ("FATAL: exception not rethrown").
    deadline = time.monotonic() + 3.0
    for t in workers:
        t.join(timeout=max(0.0, deadline - time.monotonic()))
    stuck = sum(t.is_alive() for t in workers)
    if stuck:
        print(f"bench raw child: {stuck} channel thread(s) still in Zenoh 3 s after close", file=sys.stderr)
    return 0


# ================================================================================================
# Parent: messages
# ================================================================================================
def _echo_envelope(i: int) -> dict[str, Any]:
    """The very map ``encode(Echo(...))`` packs, for the raw side to pack itself."""
    return {"kind": Echo.KIND, "v": Echo.VERSION, "src": "bench-raw", "seq": i, "ts_ns": time.time_ns(),
            "corr": f"{i:016x}", "data": {"n": i, "body": ECHO_BODY}}


def _decision(i: int) -> Decision:
    return Decision(game_id="bench", interaction=i, trigger="ping", behaviour="encourage", emotion="neutral",
                    user_state="neutral", policy="bench")


_DECISION_DATA = _decision(0).model_dump(mode="python")


def _decision_envelope(i: int, corr: str) -> dict[str, Any]:
    return {"kind": Decision.KIND, "v": Decision.VERSION, "src": "bench-raw", "seq": i, "ts_ns": time.time_ns(),
            "corr": corr, "data": {**_DECISION_DATA, "interaction": i}}


def message_sizes() -> dict[str, int]:
    """Bytes on the wire (payload only) of each benchmark message."""
    big = 123456
    return {
        "query_request": len(encode(Echo(n=big, body=ECHO_BODY), src="deliberation", seq=big, corr="f" * 16)),
        "query_reply": len(encode(Echo(n=big, body=ECHO_BODY), src="sim", seq=big, corr="f" * 16)),
        "raw_query": len(msgpack.packb(_echo_envelope(big))),
        "ping": len(encode(_decision(big), src="deliberation", seq=big, corr=f"p:{big}")),
        "pong": len(encode(PersonAct(t_ns=time.time_ns(), act="say", text=PONG_TEXT), src="sim", seq=big,
                           corr=f"p:{big}")),
        "raw_ping": len(msgpack.packb(_decision_envelope(big, f"p:{big}"))),
    }


class BenchError(RuntimeError):
    """A benchmark step that could not complete."""


# ================================================================================================
# Parent: our bus
# ================================================================================================
class Ours:
    """The parent's side through our layer: a ZenohBus named ``deliberation`` in the mesh."""

    def __init__(self, bus: ZenohBus) -> None:
        self.bus = bus
        self.echo_q = echo_queryable("sim")
        self.pub: Publisher = bus.publisher(topics.DELIB_DECISION, ROBOT)
        self.inbox = Inbox()
        bus.subscribe(topics.SIM_ACTS, ROBOT, self.inbox)
        self.seq = 0

    def ready(self) -> bool:
        try:
            self.bus.query(self.echo_q, ROBOT, Echo(n=0), timeout=0.5)
        except QueryError:
            return False
        return True

    def pubsub_ready(self) -> bool:
        self.pub.put(_decision(0), corr="p:-1")
        item = self.inbox.get(timeout=0.2)
        return item is not None

    def drain(self) -> None:
        while self.inbox.get(timeout=0) is not None:
            pass

    def query_round(self, n: int, queued: bool = False) -> list[int]:
        out = []
        bus, q, body = self.bus, ECHO_QUEUED if queued else self.echo_q, ECHO_BODY
        for _ in range(n):
            self.seq += 1
            i = self.seq
            t0 = _now_ns()
            reply = bus.query(q, ROBOT, Echo(n=i, body=body), timeout=QUERY_TIMEOUT_S)
            t1 = _now_ns()
            if reply.n != i:  # type: ignore[attr-defined]
                raise BenchError(f"echo answered n={reply.n} for {i}")  # type: ignore[attr-defined]
            out.append(t1 - t0)
        return out

    def ping_round(self, n: int) -> list[int]:
        self.drain()
        out = []
        for _ in range(n):
            self.seq += 1
            i = self.seq
            corr = f"p:{i}"
            t0 = _now_ns()
            self.pub.put(_decision(i), corr=corr)
            deadline = time.monotonic() + PONG_TIMEOUT_S
            while True:
                item = self.inbox.get(timeout=max(0.0, deadline - time.monotonic()))
                if item is None:
                    raise BenchError(f"no pong for ping {i} within {PONG_TIMEOUT_S} s")
                env, _ = decode(item.payload, expect=PersonAct)
                if env.corr == corr:
                    break
            out.append(_now_ns() - t0)
        return out

    def burst(self, n: int, rid: str) -> dict[str, Any]:
        self.drain()
        tag, want = f"b:{rid}:{n}", f"done:{rid}"
        t0 = _now_ns()
        for i in range(n):
            self.pub.put(_decision(i), corr=tag)
        sent = _now_ns()
        deadline = time.monotonic() + BURST_TIMEOUT_S
        while True:
            item = self.inbox.get(timeout=max(0.0, deadline - time.monotonic()))
            if item is None:
                st = self.bus.query(status_queryable("sim"), ROBOT, StatusRequest())
                got = st.counters.get(f"received.{topics.DELIB_DECISION.stream}")  # type: ignore[attr-defined]
                raise BenchError(f"burst {rid}: not all {n} arrived in {BURST_TIMEOUT_S} s (service count {got})")
            env, _ = decode(item.payload, expect=PersonAct)
            if env.corr == want:
                break
        t1 = _now_ns()
        return {"msgs_per_s": n / ((t1 - t0) / 1e9), "send_msgs_per_s": n / ((sent - t0) / 1e9)}


# ================================================================================================
# Parent: bare zenoh-python
# ================================================================================================
class Raw:
    """The parent's side with bare zenoh-python (its own session, its own child)."""

    def __init__(self, session: zenoh.Session) -> None:
        self.s = session
        self.seq = 0
        self.pings = {f: session.declare_publisher(raw_key(f, "ping"), encoding=MSGPACK, **EVENT_QOS)
                      for f in RAW_PUBSUB_FORMS}
        self.bursts = {f: session.declare_publisher(raw_key(f, "burst"), encoding=MSGPACK, **EVENT_QOS)
                       for f in RAW_PUBSUB_FORMS}
        self.pongs = {f: session.declare_subscriber(raw_key(f, "pong")) for f in RAW_PUBSUB_FORMS}
        self.dones = {f: session.declare_subscriber(raw_key(f, "done")) for f in RAW_PUBSUB_FORMS}

    def ready(self) -> bool:
        for form in RAW_QUERY_FORMS:
            replies = list(self.s.get(raw_key("q", form), payload=b"\x90", timeout=0.5))
            if not replies or replies[0].ok is None:
                return False
        return True

    def pubsub_ready(self) -> bool:
        ok = True
        for form in RAW_PUBSUB_FORMS:
            self.pings[form].put(msgpack.packb(_decision_envelope(-1, "p:-1")))
            deadline = time.monotonic() + 0.2
            while self.pongs[form].try_recv() is None:
                if time.monotonic() > deadline:
                    ok = False
                    break
                time.sleep(0.005)
        return ok

    def drain(self) -> None:
        for sub in (*self.pongs.values(), *self.dones.values()):
            while sub.try_recv() is not None:
                pass

    def query_round(self, form: str, n: int) -> list[int]:
        key, get, out = raw_key("q", form), self.s.get, []
        for _ in range(n):
            self.seq += 1
            i = self.seq
            t0 = _now_ns()
            payload = msgpack.packb(_echo_envelope(i))
            ok = None
            for reply in get(key, payload=payload, encoding=MSGPACK, timeout=QUERY_TIMEOUT_S):
                ok = reply.ok
                break  # like ZenohBus.query: the first reply is the answer
            if ok is None:
                raise BenchError(f"raw {form} query {i}: no ok reply")
            got = msgpack.unpackb(ok.payload.to_bytes())
            t1 = _now_ns()
            if got["seq"] != i:
                raise BenchError(f"raw {form} echo answered seq={got['seq']} for {i}")
            out.append(t1 - t0)
        return out

    def ping_round(self, form: str, n: int) -> list[int]:
        self.drain()
        pub, sub, out = self.pings[form], self.pongs[form], []
        for _ in range(n):
            self.seq += 1
            i = self.seq
            t0 = _now_ns()
            pub.put(msgpack.packb(_decision_envelope(i, f"p:{i}")))
            while True:  # recv() has no timeout: the run's watchdog bounds it
                got = msgpack.unpackb(sub.recv().payload.to_bytes())
                if got["seq"] == i:
                    break
            out.append(_now_ns() - t0)
        return out

    def burst(self, form: str, n: int, rid: str) -> dict[str, Any]:
        self.drain()
        pub, done, tag = self.bursts[form], self.dones[form], f"b:{rid}:{n}"
        t0 = _now_ns()
        for i in range(n):
            pub.put(msgpack.packb(_decision_envelope(i, tag)))
        sent = _now_ns()
        deadline = time.monotonic() + BURST_TIMEOUT_S
        while True:
            s = done.try_recv()
            if s is not None and msgpack.unpackb(s.payload.to_bytes())["corr"] == f"done:{rid}":
                break
            if time.monotonic() > deadline:
                raise BenchError(f"raw {form} burst {rid}: not all {n} arrived in {BURST_TIMEOUT_S} s")
            time.sleep(0.0005)  # polling after the send phase costs < 1 ms on a ~0.5 s burst
        t1 = _now_ns()
        return {"msgs_per_s": n / ((t1 - t0) / 1e9), "send_msgs_per_s": n / ((sent - t0) / 1e9)}


# ================================================================================================
# Parent: the run
# ================================================================================================
def _rotated(items: list[str], r: int) -> list[str]:
    k = r % len(items)
    return items[k:] + items[:k]


def _interleave(plan_rounds: int, forms: list[str], run: Callable[[str], Any]) -> dict[str, list[Any]]:
    """Run every form once per round, rotating the order each round."""
    results: dict[str, list[Any]] = {f: [] for f in forms}
    for r in range(plan_rounds):
        for form in _rotated(forms, r):
            results[form].append(run(form))
    return results


def measure(plan: Plan, children: Children, log: Callable[[str], None]) -> dict[str, Any]:
    from services.cli.ports import free_base_port

    base = free_base_port(HOST)
    raw_port = free_base_port(HOST, count=1)
    while base <= raw_port < base + len(topics.SERVICES):
        raw_port = free_base_port(HOST, count=1)

    t_start = time.monotonic()
    children.start("ours", MODULE, ["--child", "ours", "--port", str(base)])
    children.start("raw", MODULE, ["--child", "raw", "--port", str(raw_port)])
    net = NetworkSettings(host=HOST, base_port=base)
    with ZenohBus("deliberation", net.for_service("deliberation")) as bus, \
            zenoh.open(raw_config(connect=[f"tcp/{HOST}:{raw_port}"])) as rs:
        ours, raw = Ours(bus), Raw(rs)
        wait_until(ours.ready, READY_TIMEOUT_S, "the benchmark service's echo", children.check_alive)
        wait_until(raw.ready, READY_TIMEOUT_S, "the raw queryables", children.check_alive)
        wait_until(ours.pubsub_ready, READY_TIMEOUT_S, "bus ping-pong", children.check_alive)
        wait_until(raw.pubsub_ready, READY_TIMEOUT_S, "raw ping-pong", children.check_alive)
        t_ready = time.monotonic()
        log(f"children ready in {t_ready - t_start:.1f} s; warming up")

        def query(form: str, n: int) -> list[int]:
            if form.startswith("ours"):
                return ours.query_round(n, queued=form == "ours_queued")
            return raw.query_round(form, n)

        def ping(form: str, n: int) -> list[int]:
            return ours.ping_round(n) if form == "ours" else raw.ping_round(form, n)

        qforms = ["ours", "ours_queued", *RAW_QUERY_FORMS]
        pforms = ["ours", *RAW_PUBSUB_FORMS]
        for f in qforms:
            query(f, plan.warmup)
        for f in pforms:
            ping(f, plan.warmup)

        log(f"queries: {plan.rounds} rounds x {plan.queries} per form, forms {qforms}")
        q_res = _interleave(plan.rounds, qforms, lambda f: query(f, plan.queries))
        log(f"ping-pong: {plan.rounds} rounds x {plan.pings} per form, forms {pforms}")
        p_res = _interleave(plan.rounds, pforms, lambda f: ping(f, plan.pings))
        log(f"bursts: {plan.burst_rounds} rounds x {plan.burst} messages per form")
        counter = iter(range(1_000_000))

        def burst(form: str) -> dict[str, Any]:
            rid = str(next(counter))
            return ours.burst(plan.burst, rid) if form == "ours" else raw.burst(form, plan.burst, rid)

        for f in pforms:  # a small warm-up burst per form
            if f == "ours":
                ours.burst(max(1, plan.burst // 10), "w")
            else:
                raw.burst(f, max(1, plan.burst // 10), f"w{f}")
        b_res = _interleave(plan.burst_rounds, pforms, burst)
        t_done = time.monotonic()
    codes = children.stop_all()
    return {"query": q_res, "ping": p_res, "burst": b_res, "codes": codes, "ports": {"base": base, "raw": raw_port},
            "measure_s": t_done - t_ready, "startup_s": t_ready - t_start}


def figures(plan: Plan, raw_results: dict[str, Any], info: dict[str, Any], total_s: float) -> dict[str, Any]:
    q = {f: summarize_rounds(r) for f, r in raw_results["query"].items()}
    p = {f: summarize_rounds(r) for f, r in raw_results["ping"].items()}
    b = {f: {"msgs_per_s": statistics.median(x["msgs_per_s"] for x in rs),
             "min_msgs_per_s": min(x["msgs_per_s"] for x in rs),
             "max_msgs_per_s": max(x["msgs_per_s"] for x in rs),
             "send_msgs_per_s": statistics.median(x["send_msgs_per_s"] for x in rs)}
         for f, rs in raw_results["burst"].items()}
    raw_q_form = min(("callback", "channel"), key=lambda f: q[f]["p50_ms"])
    raw_p_form = min(RAW_PUBSUB_FORMS, key=lambda f: p[f]["p50_ms"])
    raw_b_form = max(RAW_PUBSUB_FORMS, key=lambda f: b[f]["msgs_per_s"])
    ratio = q["ours"]["p50_ms"] / q[raw_q_form]["p50_ms"]
    # Same figure paired round by round (each round's ours median over that round's raw median):
    # a cross-check that one noisy stretch did not favour one side.
    paired = statistics.median(
        statistics.median(o) / statistics.median(r)
        for o, r in zip(raw_results["query"]["ours"], raw_results["query"][raw_q_form], strict=True)
    )
    r3 = lambda x: round(x, 4)  # noqa: E731
    out = {
        "benchmark": "bus",
        "query_p50_ms": r3(q["ours"]["p50_ms"]),
        "query_p99_ms": r3(q["ours"]["p99_ms"]),
        "raw_query_p50_ms": r3(q[raw_q_form]["p50_ms"]),
        "raw_query_p99_ms": r3(q[raw_q_form]["p99_ms"]),
        "raw_query_form": raw_q_form,
        "overhead_ratio": round(ratio, 3),
        "overhead_bar": BAR,
        "overhead_ok": ratio < BAR,
        "overhead_ratio_paired": round(paired, 3),
        "queued_query_p50_ms": r3(q["ours_queued"]["p50_ms"]),
        "queued_overhead_ratio": round(q["ours_queued"]["p50_ms"] / q[raw_q_form]["p50_ms"], 3),
        "raw_query_forms_p50_ms": {f: r3(q[f]["p50_ms"]) for f in RAW_QUERY_FORMS},
        "overhead_ratio_vs_direct": round(q["ours"]["p50_ms"] / q["direct"]["p50_ms"], 3),
        "pubsub_rtt_p50_ms": r3(p["ours"]["p50_ms"]),
        "pubsub_rtt_p99_ms": r3(p["ours"]["p99_ms"]),
        "raw_pubsub_rtt_p50_ms": r3(p[raw_p_form]["p50_ms"]),
        "raw_pubsub_form": raw_p_form,
        "pubsub_overhead_ratio": round(p["ours"]["p50_ms"] / p[raw_p_form]["p50_ms"], 3),
        "pubsub_msgs_per_s": round(b["ours"]["msgs_per_s"]),
        "raw_pubsub_msgs_per_s": round(b[raw_b_form]["msgs_per_s"]),
        "raw_burst_form": raw_b_form,
        "throughput_ratio": round(b["ours"]["msgs_per_s"] / b[raw_b_form]["msgs_per_s"], 3),
        "detail": {"query": {f: {k: r3(v) for k, v in s.items()} for f, s in q.items()},
                   "pubsub": {f: {k: r3(v) for k, v in s.items()} for f, s in p.items()},
                   "burst": {f: {k: round(v) for k, v in s.items()} for f, s in b.items()}},
        "message_bytes": message_sizes(),
        "plan": asdict(plan),
        "startup_s": round(raw_results["startup_s"], 2),
        "total_s": round(total_s, 1),
        "child_exit_codes": raw_results["codes"],
        "machine": {**info, "loadavg_1m_end": round(os.getloadavg()[0], 2)},
    }
    return out


def render(fig: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=120)
    d = fig["detail"]
    m = fig["machine"]
    console.print(f"[bold]bus benchmark[/bold]  {m['date']}  {m['cpu_count']} CPU ({m['cpu_model']}), "
                  f"Python {m['python']}, zenoh {m['zenoh']}, load {m['loadavg_1m_start']}→{m['loadavg_1m_end']}")
    sizes = fig["message_bytes"]
    console.print(f"payloads: query {sizes['query_request']}/{sizes['query_reply']} B (raw {sizes['raw_query']} B), "
                  f"ping {sizes['ping']} B, pong {sizes['pong']} B (raw ping {sizes['raw_ping']} B)")
    t = Table(title="round-trip latency (ms): p50 = median of per-round medians; p90/p99 over all samples")
    for col in ("measurement", "p50", "p90", "p99", "round p50 min–max", "samples"):
        t.add_column(col, justify="left" if col == "measurement" else "right")
    names = {
        ("query", "ours"): "query · ours (ZenohBus.query → Service echo, inline)",
        ("query", "ours_queued"): "query · ours, answered on the loop thread",
        ("query", "callback"): "query · raw, callback queryable",
        ("query", "channel"): "query · raw, channel queryable + thread",
        ("query", "direct"): "query · raw, direct callback (info only)",
        ("pubsub", "ours"): "ping-pong · ours (Publisher → Service → Publisher)",
        ("pubsub", "callback"): "ping-pong · raw, callback subscriber",
        ("pubsub", "channel"): "ping-pong · raw, channel subscriber + thread",
    }
    for (fam, form), label in names.items():
        s = d[fam][form]
        t.add_row(label, f"{s['p50_ms']:.3f}", f"{s['p90_ms']:.3f}", f"{s['p99_ms']:.3f}",
                  f"{s['round_p50_min_ms']:.3f}–{s['round_p50_max_ms']:.3f}", str(int(s["samples"])))
    console.print(t)
    tb = Table(title=f"one-way burst, BLOCK, counted by the receiver ({fig['plan']['burst']} msgs)")
    for col in ("measurement", "msgs/s (median)", "min–max", "sender msgs/s"):
        tb.add_column(col, justify="left" if col == "measurement" else "right")
    for form, label in (("ours", "burst · ours (Publisher → Service handler)"),
                        ("callback", "burst · raw, callback subscriber"),
                        ("channel", "burst · raw, channel subscriber + thread")):
        s = d["burst"][form]
        tb.add_row(label, f"{s['msgs_per_s']:,}", f"{s['min_msgs_per_s']:,}–{s['max_msgs_per_s']:,}",
                   f"{s['send_msgs_per_s']:,}")
    console.print(tb)
    ts = Table(title="ratios (ours / fastest idiomatic bare zenoh)")
    for col in ("figure", "value", "bar"):
        ts.add_column(col, justify="left" if col == "figure" else "right")
    ok = "[green]OK[/green]" if fig["overhead_ok"] else "[red]MISSED[/red]"
    ts.add_row(f"overhead_ratio (query p50, vs raw {fig['raw_query_form']})", f"{fig['overhead_ratio']:.3f}",
               f"< {BAR} {ok}")
    ts.add_row("  same, median of per-round ratios (cross-check)", f"{fig['overhead_ratio_paired']:.3f}", "")
    ts.add_row("query p50 ratio, answered on the loop thread (not inline)", f"{fig['queued_overhead_ratio']:.3f}", "")
    ts.add_row("query p50 vs raw direct callback (info)", f"{fig['overhead_ratio_vs_direct']:.3f}", "")
    ts.add_row(f"pub/sub RTT p50 ratio (vs raw {fig['raw_pubsub_form']})", f"{fig['pubsub_overhead_ratio']:.3f}", "")
    ts.add_row(f"throughput ratio (vs raw {fig['raw_burst_form']})", f"{fig['throughput_ratio']:.3f}", "")
    console.print(ts)
    console.print(f"total {fig['total_s']} s (startup {fig['startup_s']} s)")


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.bus", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer rounds and messages (smoke run, ~15 s)")
    ap.add_argument("--rounds", type=int, help="interleaved rounds per latency figure")
    ap.add_argument("--queries", type=int, help="queries (and pings) per form per round")
    ap.add_argument("--burst", type=int, help="messages per throughput burst")
    ap.add_argument("--budget", type=float, help="abort the whole run after this many seconds (default 150)")
    ap.add_argument("--child", choices=("ours", "raw"), help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    args = parse_args(argv)
    if args.child == "ours":
        return child_ours(args.port)
    if args.child == "raw":
        return child_raw(args.port)

    plan = Plan.quick() if args.quick else Plan()
    over = {k: v for k, v in (("rounds", args.rounds), ("queries", args.queries), ("pings", args.queries),
                              ("burst", args.burst), ("budget_s", args.budget)) if v}
    plan = Plan(**{**asdict(plan), **over})
    t0 = time.monotonic()
    info = machine_info()
    children = Children()

    def on_term(*_: object) -> None:
        raise SystemExit(143)

    signal.signal(signal.SIGTERM, on_term)
    watchdog = start_watchdog(plan.budget_s, children.kill_all, "bus")
    log = lambda s: print(f"[bus] {s}", file=sys.stderr, flush=True)  # noqa: E731
    try:
        results = measure(plan, children, log)
    except (BenchError, TimeoutError, QueryError, RuntimeError) as exc:
        children.stop_all()
        print(f"benchmark failed: {exc}", file=sys.stderr)
        print(json.dumps({"benchmark": "bus", "error": str(exc)}))
        return 1
    except KeyboardInterrupt:
        children.stop_all()
        print(json.dumps({"benchmark": "bus", "error": "interrupted"}))
        return 130
    finally:
        children.stop_all()
        watchdog.cancel()
    fig = figures(plan, results, info, time.monotonic() - t0)
    render(fig)
    print(json.dumps(fig), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
