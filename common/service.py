"""The service base: declared inputs, outputs and queryables, and a lifecycle.

A service subclasses :class:`Service`, names its config class, and marks handlers::

    class PhysioService(Service):
        name = "physio"
        config_class = PhysioConfig
        outputs = (topics.PHYSIO_HEART_RATE, topics.PHYSIO_SENSOR)

        @on(topics.DELIB_GAME)
        def game_changed(self, msg: GameEvent, env: Envelope) -> None: ...

Lifecycle: ``__init__`` only stores the config (no I/O); :meth:`configure` validates and builds
backends; :meth:`start` opens the bus, declares subscriptions, queryables and publishers, and
declares the liveliness token last; :meth:`stop` runs on SIGINT/SIGTERM and undeclares
everything. All handlers, timers and queries run one at a time: on the loop thread, or, for a
queryable marked ``inline`` (quick answers such as ``status``), on Zenoh's callback thread
when the loop is idle, under the same lock.
"""

from __future__ import annotations

import heapq
import itertools
import json
import logging
import os
import signal
import socket
import sys
import threading
import time
from collections import Counter
from collections.abc import Callable
from dataclasses import dataclass
from typing import Any, ClassVar

import zenoh

from common.bus import Inbox, InboxItem, Publisher, QueryError, Request, ZenohBus
from common.config import ServiceConfig
from common.messages.base import DecodeError, Envelope, Message, decode, decode_envelope
from common.messages.fields import MAX_MAP_ITEMS
from common.messages.system import MAX_COUNTERS, MAX_NOTE_CHARS, MAX_NOTES, Echo, ServiceStatus, StatusRequest
from common.topics import (
    Queryable,
    Topic,
    echo_queryable,
    liveliness_key,
    liveliness_pattern,
    parse_liveliness_key,
    status_queryable,
)

log = logging.getLogger(__name__)

Handler = Callable[[Any, Message, Envelope], None]
_LOG_FIRST_N = 20


def on(topic: Topic) -> Callable[[Handler], Handler]:
    """Mark a method as the handler of ``topic`` (for this service's robot)."""

    def mark(fn: Handler) -> Handler:
        fn.__brian_topic__ = topic  # type: ignore[attr-defined]
        return fn

    return mark


def serve(queryable: Queryable, *, inline: bool = False) -> Callable[[Callable[..., Message]], Callable[..., Message]]:
    """Mark a method as the server of ``queryable``; it returns the reply message.

    Args:
        queryable: The queryable served.
        inline: Answer on Zenoh's callback thread when the loop is idle and nothing that
            arrived earlier is waiting, saving the hop to the loop thread. Handlers still run
            one at a time (an inline answer holds the same lock as the loop), and a query that
            arrives while the loop is busy, or behind queued items, is queued as usual. Only for
            quick handlers that neither publish, query nor set timers (an inline handler may
            run on a Zenoh thread, and must not call Zenoh other than to reply).
    """

    def mark(fn: Callable[..., Message]) -> Callable[..., Message]:
        fn.__brian_queryable__ = queryable  # type: ignore[attr-defined]
        fn.__brian_inline__ = inline  # type: ignore[attr-defined]
        return fn

    return mark


def _inline(fn: Callable[..., Message]) -> Callable[..., Message]:
    """The framework's own quick queryables (status, echo) are answered inline (see :func:`serve`)."""
    fn.__brian_inline__ = True  # type: ignore[attr-defined]
    return fn


class ServeError(Exception):
    """Raised by a query handler to send an error reply with a code."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(order=True)
class _Timer:
    deadline: float
    order: int
    fn: Callable[[], None]
    period: float | None
    cancelled: bool = False

    def cancel(self) -> None:
        """Stop the timer from firing (again)."""
        self.cancelled = True


class Service:
    """Base class of every Brian service process. See the module docstring."""

    name: ClassVar[str] = ""
    config_class: ClassVar[type[ServiceConfig]] = ServiceConfig
    outputs: ClassVar[tuple[Topic, ...]] = ()
    watches: ClassVar[tuple[str, ...]] = ()
    """Services whose liveliness this one tracks (``peers_alive`` in status, :meth:`on_peer`)."""

    _topic_handlers: ClassVar[dict[Topic, str]] = {}
    _query_handlers: ClassVar[dict[Queryable, str]] = {}

    def __init_subclass__(cls, **kwargs: Any) -> None:
        super().__init_subclass__(**kwargs)
        topics_: dict[Topic, str] = {}
        queries: dict[Queryable, str] = {}
        for klass in reversed(cls.__mro__):
            for attr, fn in vars(klass).items():
                topic = getattr(fn, "__brian_topic__", None)
                if topic is not None:
                    if topic in topics_ and topics_[topic] != attr:
                        raise TypeError(f"{cls.__name__}: two handlers for {topic.stream}")
                    topics_[topic] = attr
                q = getattr(fn, "__brian_queryable__", None)
                if q is not None:
                    if q in queries and queries[q] != attr:
                        raise TypeError(f"{cls.__name__}: two handlers for queryable {q.name}")
                    queries[q] = attr
        cls._topic_handlers = topics_
        cls._query_handlers = queries

    def __init__(self, config: ServiceConfig) -> None:
        """Store the config; nothing else happens until :meth:`configure`.

        Args:
            config: This service's validated config.
        """
        self.config = config
        self.robot = config.common.robot
        self.current_robot = self.robot
        self.state = "created"
        self.counters: Counter[str] = Counter()
        self.peers_alive: dict[str, bool] = {}
        self.bus: ZenohBus | None = None
        self._inbox = Inbox()
        self._publishers: dict[tuple[Topic, str], Publisher] = {}
        self._subs: dict[str, tuple[Topic, Callable[[Message, Envelope], None], str]] = {}
        self._extra_handlers: list[tuple[Topic, Callable[[Message, Envelope], None]]] = []
        self._queries: dict[str, tuple[Queryable, Callable[..., Message], str]] = {}
        self._timers: list[_Timer] = []
        self._timer_order = itertools.count()
        self._stop = threading.Event()
        # Held while anything runs a handler, a timer or a lifecycle hook: the loop thread, or
        # a Zenoh thread answering an inline query. So handlers run one at a time either way.
        self._handling = threading.RLock()
        self._inline_ok = False  # from the end of a successful start until stop begins
        self._started_ns = 0
        self._started_mono = time.monotonic()
        self._log_counts: Counter[str] = Counter()

    # -- hooks for subclasses ------------------------------------------------------------------
    def configure(self) -> None:
        """Validate config and build backends (no network yet). Subclasses extend it."""

    def on_start(self) -> None:
        """Called on the loop thread once everything is declared; an exception here stops the service."""

    def on_stop(self) -> None:
        """Called on the loop thread before the bus closes: finish or abandon work cleanly.

        Runs once configure has completed, even if the bus or on_start failed afterwards, so it
        must cope with a service that was configured but never started.
        """

    def on_peer(self, service: str, alive: bool) -> None:
        """Called when a watched service appears or disappears."""

    def backends(self) -> dict[str, str]:
        """The backend chosen for each role, for status (``{"source": "sim"}``)."""
        return {}

    def robots(self) -> list[str]:
        """The robots this process serves (one by default; deliberation may serve several)."""
        return [self.robot]

    def peer_key(self, service: str, robot: str | None = None) -> str:
        """The ``peers_alive`` key of ``service`` on ``robot`` (bare for this process's own robot)."""
        robot = robot or self.current_robot
        return service if robot == self.robot else f"{robot}/{service}"

    def status_notes(self) -> list[str]:
        """Human-readable remarks for status (``"physio is gone: performance-only user state"``)."""
        return []

    # -- helpers for subclasses ----------------------------------------------------------------
    def add_handler(self, topic: Topic, fn: Callable[[Message, Envelope], None]) -> None:
        """Subscribe ``fn`` to ``topic`` (for backends, before :meth:`start`)."""
        if self.state not in ("created", "configured"):
            raise RuntimeError("handlers are added before the service starts")
        self._extra_handlers.append((topic, fn))

    def publish(self, topic: Topic, msg: Message, corr: str | None = None, robot: str | None = None) -> None:
        """Publish ``msg`` on a declared output, for ``robot`` (default: the one being handled)."""
        pub = self._publishers.get((topic, robot or self.current_robot))
        if pub is None:
            raise KeyError(f"{self.name} does not declare output {topic.stream} for robot {robot or self.current_robot}")
        pub.put(msg, corr=corr)
        self.counters[f"published.{topic.stream}"] += 1

    def query(self, queryable: Queryable, request: Message, timeout: float = 2.0) -> Message:
        """Ask a queryable on this robot (from the loop thread); raises :class:`QueryError`."""
        assert self.bus is not None
        return self.bus.query(queryable, self.current_robot, request, timeout)

    def call_later(self, delay_s: float, fn: Callable[[], None]) -> _Timer:
        """Run ``fn`` on the loop after ``delay_s`` seconds of wall time (for the current robot)."""
        t = _Timer(time.monotonic() + max(0.0, delay_s), next(self._timer_order), self._bound(fn), None)
        heapq.heappush(self._timers, t)
        return t

    def every(self, period_s: float, fn: Callable[[], None]) -> _Timer:
        """Run ``fn`` on the loop every ``period_s`` seconds."""
        t = _Timer(time.monotonic() + period_s, next(self._timer_order), self._bound(fn), period_s)
        heapq.heappush(self._timers, t)
        return t

    def call_soon_threadsafe(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` on the loop; callable from any thread (backends' reader threads)."""
        self._inbox.put(InboxItem("call", "", fn=fn))

    def _bound(self, fn: Callable[[], None]) -> Callable[[], None]:
        robot = self.current_robot

        def run() -> None:
            self.current_robot = robot
            fn()

        run.__name__ = getattr(fn, "__name__", "timer")
        return run

    def scaled(self, seconds: float) -> float:
        """Wall seconds for ``seconds`` of world time under the configured time scale."""
        return seconds / self.config.common.time_scale

    # -- lifecycle -----------------------------------------------------------------------------
    def start(self) -> None:
        """Open the bus and declare inputs, queryables, outputs, then the liveliness token."""
        if self.state == "created":
            self.configure()
            self.state = "configured"
        self.bus = ZenohBus(self.name, self.config.zenoh_for(self.name)).open()
        handlers = [(t, getattr(self, attr)) for t, attr in self._topic_handlers.items()]
        for robot in self.robots():
            for topic, fn in handlers + self._extra_handlers:
                key = topic.key(robot)
                if key in self._subs:
                    prev = self._subs[key][1]
                    self._subs[key] = (topic, _chain(prev, fn), robot)
                    continue
                self._subs[key] = (topic, fn, robot)
                self.bus.subscribe(topic, robot, self._inbox)
            own = {status_queryable(self.name): self._serve_status, echo_queryable(self.name): self._serve_echo}
            own.update({q: getattr(self, attr) for q, attr in self._query_handlers.items()})
            for q, fn in own.items():
                inline = self._answer_inline if getattr(fn, "__brian_inline__", False) else None
                self._queries[self.bus.serve(q, robot, self._inbox, inline)] = (q, fn, robot)
            for topic in self.outputs:
                self._publishers[(topic, robot)] = self.bus.publisher(topic, robot)
            if self.watches:
                self.peers_alive.update({self.peer_key(s, robot): False for s in self.watches})
                self.bus.watch_liveliness(liveliness_pattern(robot), self._inbox)
        with self._handling:  # no inline answer before on_start has run
            self._started_ns, self._started_mono = time.time_ns(), time.monotonic()
            self.state = "active"
            for robot in self.robots():
                self.bus.declare_token(liveliness_key(robot, self.name))
            log.info("%s started on robot(s) %s, config %s", self.name, ", ".join(self.robots()),
                     json.dumps(self.config.redacted()))
            # Unlike a handler's, a start-up failure (a store that will not open) is fatal: the
            # process exits with the error rather than serve without what it needs.
            self.on_start()
            self._inline_ok = True

    def request_stop(self) -> None:
        """Ask the loop to stop (thread- and signal-safe)."""
        self._stop.set()
        self._inbox.wake()

    def stop(self) -> None:
        """Finish: the on_stop hook, then undeclare everything and close the session.

        on_stop runs only if :meth:`configure` completed: a service whose configure failed
        has nothing of its own to release, and its half-built attributes would only turn the
        real error into a second one.
        """
        if self.state == "stopped":
            return
        configured = self.state != "created"
        self.state = "stopping"
        self._inline_ok = False
        if configured:
            with self._handling:
                self._safe(self.on_stop)
        if self.bus is not None:
            self.bus.close()
        self.state = "stopped"
        log.info("%s stopped", self.name)

    def run(self, install_signals: bool = True) -> int:
        """The whole life of the process: start, loop until asked to stop, stop. Returns 0."""
        if install_signals and threading.current_thread() is threading.main_thread():
            for sig in (signal.SIGINT, signal.SIGTERM):
                signal.signal(sig, lambda *_: self.request_stop())
        try:
            self.start()
            self.loop()
        finally:
            self.stop()
        return 0

    def loop(self) -> None:
        """Process inbox items and timers until :meth:`request_stop`."""
        while not self._stop.is_set():
            self.run_once(self._next_timeout())

    def run_once(self, timeout: float | None) -> None:
        """Fire due timers, then handle at most one inbox item (waiting up to ``timeout``)."""
        with self._handling:
            self._fire_timers()
        item = self._inbox.get(timeout)
        if item is not None:
            with self._handling:
                try:
                    self._dispatch(item)
                except Exception:  # noqa: BLE001 - one bad item must not end the service's loop
                    self.counters["handler_errors"] += 1
                    self._log_limited(f"item:{item.kind}", logging.ERROR, "%s: an inbox item (%s %s) could not "
                                      "be handled", self.name, item.kind, item.key, exc_info=True)
                finally:
                    self._inbox.settle()

    def _answer_inline(self, item: InboxItem) -> bool:
        """Answer an inline queryable's query on the calling (Zenoh) thread if nothing is being
        handled and nothing that arrived before it is waiting; False to have it queued instead
        (so it never overtakes a sample or query already in the inbox)."""
        if not self._inline_ok or not self._handling.acquire(blocking=False):
            return False
        try:
            if not self._inline_ok or self._inbox.pending:
                return False
            self.counters["queries_inline"] += 1
            self._on_query(item)
            return True
        finally:
            self._handling.release()

    # -- internals -----------------------------------------------------------------------------
    def _next_timeout(self) -> float:
        while self._timers and self._timers[0].cancelled:
            heapq.heappop(self._timers)
        if not self._timers:
            return 0.5
        return max(0.0, min(0.5, self._timers[0].deadline - time.monotonic()))

    def _fire_timers(self) -> None:
        now = time.monotonic()
        while self._timers and self._timers[0].deadline <= now:
            t = heapq.heappop(self._timers)
            if t.cancelled:
                continue
            if t.period is not None:
                t.deadline += t.period
                if t.deadline <= now:  # late by more than a period: skip the missed ticks, never fire twice
                    t.deadline = now + t.period
                heapq.heappush(self._timers, t)
            self._safe(t.fn)

    def _safe(self, fn: Callable[[], None]) -> None:
        try:
            fn()
        except Exception:  # noqa: BLE001 - one bad handler must not stop the service
            self.counters["handler_errors"] += 1
            name = getattr(fn, "__name__", repr(fn))
            self._log_limited(f"handler:{name}", logging.ERROR, "%s: handler %s failed", self.name, name,
                              exc_info=True)

    def _log_limited(self, key: str, level: int, fmt: str, *args: object, logger: logging.Logger | None = None,
                     exc_info: bool = False) -> None:
        """Log the first few of each ``key``, then every 1000th, with the count so far (a timer
        failing at 2 Hz would otherwise write 170,000 tracebacks a day; the counters count all)."""
        n = self._log_counts[key] = self._log_counts[key] + 1
        if n <= _LOG_FIRST_N or n % 1000 == 0:
            (logger or log).log(level, fmt + " (%d so far)", *args, n, exc_info=exc_info)

    def _reject(self, where: str, key: str, payload: bytes, err: DecodeError) -> None:
        self.counters[f"rejected.{err.reason}"] += 1
        self.counters["rejected"] += 1
        try:
            src = decode_envelope(payload)[0].src
        except DecodeError:
            src = "?"
        self._log_limited(f"rejected:{err.reason}", logging.WARNING, "%s: rejected %s on %s from %s: %s",
                          self.name, where, key, src, err)

    def _dispatch(self, item: InboxItem) -> None:
        if item.kind == "call":
            self.current_robot = self.robot
            self._safe(item.fn)  # type: ignore[arg-type]
        elif item.kind == "sample":
            self._on_sample(item)
        elif item.kind == "query":
            self._on_query(item)
        elif item.kind == "liveliness":
            self._on_liveliness(item)

    def _on_sample(self, item: InboxItem) -> None:
        entry = self._subs.get(item.key)
        if entry is None:
            return
        topic, fn, robot = entry
        self.current_robot = robot
        try:
            env, msg = decode(item.payload, expect=topic.model)
        except DecodeError as err:
            self._reject("message", item.key, item.payload, err)
            return
        self.counters[f"received.{topic.stream}"] += 1
        self._safe(lambda: fn(msg, env))

    def _on_query(self, item: InboxItem) -> None:
        queryable, fn, robot = self._queries[item.key]
        self.current_robot = robot
        assert self.bus is not None
        req, err = self.bus.make_request(item, queryable)
        if err is not None:
            self._reject("query", item.key, item.payload, err)
            req.error(err.reason, str(err))
            return
        self._answer(req, fn)

    def _answer(self, req: Request, fn: Callable[..., Message]) -> None:
        try:
            reply = fn(req.message, req.envelope)
            req.reply(reply)
        except ServeError as exc:
            req.error(exc.code, str(exc))
        except QueryError as exc:
            req.error(exc.code, str(exc))
        except Exception as exc:  # noqa: BLE001 - the querier gets an error reply, never silence
            self.counters["handler_errors"] += 1
            self._log_limited(f"query:{req.key}", logging.ERROR, "%s: query %s failed", self.name, req.key,
                              exc_info=True)
            req.error("internal", f"{type(exc).__name__}: {exc}")

    def _on_liveliness(self, item: InboxItem) -> None:
        parsed = parse_liveliness_key(item.key)
        if parsed is None or parsed[0] not in self.robots() or parsed[1] not in self.watches:
            return
        robot, service = parsed
        self.current_robot = robot
        key = self.peer_key(service, robot)
        if self.peers_alive.get(key) == item.alive:
            return
        self.peers_alive[key] = item.alive
        log.log(logging.INFO if item.alive else logging.WARNING, "%s: %s is %s", self.name, key,
                "alive" if item.alive else "gone")
        self._safe(lambda: self.on_peer(service, item.alive))

    @_inline
    def _serve_status(self, req: StatusRequest, env: Envelope | None) -> ServiceStatus:
        # A process serving many robots can have more notes, counters or peers than a status
        # holds: notes and counters are summarised, peers cut, never a status that fails to build.
        notes = [n if len(n) <= MAX_NOTE_CHARS else n[: MAX_NOTE_CHARS - 1] + "…" for n in self.status_notes()]
        if len(notes) > MAX_NOTES:
            notes = [*notes[: MAX_NOTES - 1], f"... and {len(notes) - MAX_NOTES + 1} more notes"]
        counters = dict(self.counters)
        if len(counters) > MAX_COUNTERS:
            kept = sorted(counters)[: MAX_COUNTERS - 1]
            counters = {**{k: counters[k] for k in kept}, "counters_not_shown": len(counters) - len(kept)}
        peers = dict(sorted(self.peers_alive.items())[:MAX_MAP_ITEMS])
        return ServiceStatus(
            service=self.name,
            robot=self.robot,
            host=socket.gethostname(),
            pid=os.getpid(),
            state=self.state,
            started_ns=self._started_ns,
            uptime_s=time.monotonic() - self._started_mono,  # not the wall clock, which may step
            backends=self.backends(),
            config=self.config.redacted(),
            counters=counters,
            peers_alive=peers,
            notes=notes,
        )

    @_inline
    def _serve_echo(self, req: Echo, env: Envelope | None) -> Echo:
        return req


def _chain(a: Callable[[Message, Envelope], None], b: Callable[[Message, Envelope], None]) -> Callable[..., None]:
    def both(msg: Message, env: Envelope) -> None:
        try:
            a(msg, env)
        finally:
            b(msg, env)  # the second handler gets the message even if the first failed

    return both


def run_service(cls: type[Service], profile: str | None = None, config_path: str | None = None) -> int:
    """Entry point of ``python -m services.<name>``: load config, set up logging, run."""
    from common.config import ConfigError, load_config

    try:
        config = load_config(cls.config_class, cls.name, profile=profile, path=config_path)
    except ConfigError as exc:
        print(f"{cls.name}: {exc}", file=sys.stderr)  # before logging is set up; no traceback
        return 2
    logging.basicConfig(
        level=config.common.log_level,
        format=f"%(asctime)s {cls.name} %(levelname)s %(message)s",
    )
    try:
        return cls(config).run()
    except ConfigError as exc:  # found as the session opens: a certificate file it cannot read
        logging.getLogger(__name__).error("%s: %s", cls.name, exc)
        return 2
    except zenoh.ZError as exc:
        # Most often a client that found no router within connect/timeout_ms: one line, not a
        # traceback, then exit 1 for the supervisor (or systemd) to try again.
        z = config.zenoh_for(cls.name)
        timeout = z.extra.get("connect/timeout_ms")
        logging.getLogger(__name__).error(
            "%s: cannot open its Zenoh session (%s, connecting to %s%s): %s", cls.name, z.mode,
            ", ".join(z.connect) or "nothing", f" within {timeout} ms" if timeout else "",
            str(exc).split(" at /")[0])
        return 1
