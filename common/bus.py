"""The Zenoh bus: one session, typed publish/subscribe/query/serve and liveliness.

zenoh-python forbids calling Zenoh (or blocking) inside its callbacks. Every callback declared
here does one thing: it hands the raw sample or query to an :class:`Inbox`, which the owning
service drains on its own loop thread. Handlers therefore run one at a time, off Zenoh's threads,
and may publish or query freely.

The callbacks are plain functions, which zenoh-python runs on one Python thread of its own per
entity. Running them on Zenoh's network thread instead (``handlers.Callback(fn, indirect=False)``)
was slower for queries and pub/sub alike (docs/benchmarks.md, "bus").
"""

from __future__ import annotations

import functools
import itertools
import json
import logging
import os
import queue
import threading
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import Any

import zenoh

from common.config import ZenohSettings
from common.messages.base import DecodeError, Envelope, Message, decode, encode
from common.messages.fields import MAX_REASON_CHARS, MAX_TEXT_CHARS
from common.messages.system import ErrorReply
from common.topics import Priority, Queryable, Topic

log = logging.getLogger(__name__)

_PRIORITY = {
    Priority.REAL_TIME: zenoh.Priority.REAL_TIME,
    Priority.INTERACTIVE_HIGH: zenoh.Priority.INTERACTIVE_HIGH,
    Priority.DATA: zenoh.Priority.DATA,
}


@functools.cache
def encoding_for(model: type[Message]) -> zenoh.Encoding:
    """The Zenoh encoding mirroring the envelope: ``application/msgpack;<kind>/<v>``."""
    return zenoh.Encoding("application/msgpack").with_schema(f"{model.KIND}/{model.VERSION}")


class QueryError(RuntimeError):
    """A query that got no usable answer: no replier, a timeout, or an error reply.

    Attributes:
        code: ``no_reply``, ``timeout``, ``bad_reply`` or the error code the server sent.
    """

    def __init__(self, code: str, message: str) -> None:
        super().__init__(f"{code}: {message}")
        self.code = code


@dataclass(slots=True)
class InboxItem:
    """One item handed from a Zenoh thread to a service loop."""

    kind: str  # "sample", "query", "liveliness", "call"
    key: str
    payload: bytes = b""
    query: Any = None
    alive: bool = False
    fn: Callable[[], None] | None = None


class Inbox:
    """A thread-safe queue from Zenoh callbacks to one consumer loop.

    Keys registered with ``keep_latest`` hold at most one pending item: a newer sample replaces
    an unprocessed older one (sensor streams), so a slow handler never builds a backlog there.
    Built on ``queue.SimpleQueue`` (a C queue) because a Condition-based queue doubled the
    latency of a query (measured in benchmarks/bus.py).

    The consumer calls :meth:`settle` once it has handled an item it got; :attr:`pending`
    (items put and not yet settled, the one being handled included) then tells whether anything
    that arrived earlier is still waiting, which an inline answer must not overtake.
    """

    def __init__(self) -> None:
        self._q: queue.SimpleQueue[InboxItem] = queue.SimpleQueue()
        self._lock = threading.Lock()
        self._latest: dict[str, InboxItem] = {}
        self.replaced = 0
        self._arrived = 0  # items to handle (a replaced keep-latest sample does not add one)
        self._settled = 0

    def put(self, item: InboxItem, keep_latest: bool = False) -> None:
        """Add an item (never blocks for long: safe from a Zenoh callback)."""
        if keep_latest:
            with self._lock:
                fresh = item.key not in self._latest
                if fresh:
                    self._arrived += 1
                else:
                    self.replaced += 1
                self._latest[item.key] = item
            if fresh:
                self._q.put(InboxItem("latest", item.key))
        else:
            with self._lock:
                self._arrived += 1
            self._q.put(item)

    def settle(self) -> None:
        """The consumer has handled an item it got from :meth:`get`."""
        with self._lock:
            self._settled += 1

    @property
    def pending(self) -> int:
        """Items put and not yet settled (queued, or being handled)."""
        with self._lock:
            return self._arrived - self._settled

    def get(self, timeout: float | None) -> InboxItem | None:
        """The next item, or None after ``timeout`` seconds (None = wait forever) or a :meth:`wake`."""
        try:
            item = self._q.get(timeout=timeout)
        except queue.Empty:
            return None
        if item.kind == "wake":
            return None  # not an item: nothing to settle
        if item.kind == "latest":
            with self._lock:
                return self._latest.pop(item.key)
        return item

    def wake(self) -> None:
        """Wake a waiting consumer (:meth:`get` returns None). Takes no lock, so a signal handler
        may call it while the same thread is inside :meth:`put` or :meth:`get`
        (``SimpleQueue.put`` is reentrant)."""
        self._q.put(InboxItem("wake", ""))

    def __len__(self) -> int:
        return self._q.qsize()


@dataclass(slots=True)
class Request:
    """A query received by a service, decoded, to be answered exactly once."""

    key: str
    envelope: Envelope | None
    message: Message | None
    want_json: bool
    _query: Any
    _bus: ZenohBus
    _reply_model: type[Message]
    answered: bool = field(default=False)

    def reply(self, msg: Message) -> None:
        """Answer with ``msg`` (JSON text instead of msgpack if the querier asked ``?format=json``);
        a reply that cannot be built is answered with an ``internal`` error instead."""
        if self.answered:
            return
        try:
            if not isinstance(msg, self._reply_model):
                raise TypeError(f"the handler returned {type(msg).__name__}, not {self._reply_model.__name__}")
            if self.want_json:
                payload: Any = json.dumps(msg.model_dump(mode="json"))
            else:
                corr = self.envelope.corr if self.envelope else None
                payload = encode(msg, src=self._bus.name, seq=self._bus.next_seq(), corr=corr)
        except Exception as exc:  # noqa: BLE001 - the querier is told, never left to time out
            self.error("internal", f"the reply could not be built: {type(exc).__name__}: {exc}")
            return
        self.answered = True
        try:
            if self.want_json:
                self._query.reply(self._query.key_expr, payload)
            else:
                self._query.reply(self._query.key_expr, payload, encoding=encoding_for(type(msg)))
        finally:
            self._query.drop()

    def error(self, code: str, message: str) -> None:
        """Answer with an error reply (a query never gets silence); a message longer than the
        reply holds is cut, a code longer than a reason is cut too."""
        if self.answered:
            return
        self.answered = True
        code = code[:MAX_REASON_CHARS]
        if len(message) > MAX_TEXT_CHARS:
            message = message[: MAX_TEXT_CHARS - 1] + "…"
        err = ErrorReply(code=code, message=message)
        try:
            if self.want_json:
                self._query.reply_err(json.dumps(err.model_dump(mode="json")))
            else:
                self._query.reply_err(
                    encode(err, src=self._bus.name, seq=self._bus.next_seq()), encoding=encoding_for(ErrorReply)
                )
        finally:
            self._query.drop()


class Publisher:
    """A declared Zenoh publisher for one topic, encoding messages into envelopes."""

    def __init__(self, bus: ZenohBus, topic: Topic, robot: str) -> None:
        d = topic.delivery
        self.topic = topic
        self.key = topic.key(robot)
        self._bus = bus
        self._seq = 0
        self._pub = bus.session.declare_publisher(
            self.key,
            encoding=encoding_for(topic.model),
            congestion_control=zenoh.CongestionControl.BLOCK if d.block else zenoh.CongestionControl.DROP,
            priority=_PRIORITY[d.priority],
            express=d.express,
        )

    def put(self, msg: Message, corr: str | None = None) -> None:
        """Publish ``msg``; it must be the topic's model."""
        if not isinstance(msg, self.topic.model):
            raise TypeError(f"{self.key} carries {self.topic.model.KIND}, not {msg.KIND}")
        self._seq += 1
        self._pub.put(encode(msg, src=self._bus.name, seq=self._seq, corr=corr))

    def undeclare(self) -> None:
        """Release the publisher."""
        self._pub.undeclare()


class ZenohBus:
    """One Zenoh session for one process, named after the service (or tool) that owns it.

    Use as a context manager: leaving it undeclares everything and closes the session, which is
    what lets a process with callback subscribers exit (zenoh-python#434).
    """

    def __init__(self, name: str, settings: ZenohSettings) -> None:
        self.name = name
        self.settings = settings
        self.session: zenoh.Session | None = None
        self._entities: list[Any] = []
        self._seq = itertools.count(1)
        # A correlation id only has to tell this process's queries apart: a random per-session
        # prefix and the sequence number cost a fraction of uuid4().
        self._corr_prefix = os.urandom(4).hex()

    # -- lifecycle ---------------------------------------------------------------------------
    def open(self) -> ZenohBus:
        """Open the session (peers retry unreachable endpoints in the background).

        Raises:
            ConfigError: A certificate or key file it is configured with cannot be read.
            zenoh.ZError: Zenoh could not open the session (a client that found no router).
        """
        self.settings.check_files()
        self.session = zenoh.open(self.settings.to_zenoh())
        return self

    def close(self) -> None:
        """Undeclare every entity and close the session; safe to call twice."""
        if self.session is None:
            return
        for ent in reversed(self._entities):
            try:
                ent.undeclare()
            except Exception:  # noqa: BLE001 - closing must go on whatever one entity does
                log.debug("undeclare failed", exc_info=True)
        self._entities.clear()
        try:
            self.session.close()
        finally:
            self.session = None

    def __enter__(self) -> ZenohBus:
        return self.open()

    def __exit__(self, *exc: object) -> None:
        self.close()

    def next_seq(self) -> int:
        """A process-wide sequence number for replies and one-off messages."""
        return next(self._seq)  # one C call: atomic under the GIL, so no lock

    # -- pub/sub -----------------------------------------------------------------------------
    def publisher(self, topic: Topic, robot: str) -> Publisher:
        """Declare a publisher for ``topic`` on ``robot``."""
        pub = Publisher(self, topic, robot)
        self._entities.append(pub)
        return pub

    def subscribe_raw(self, key: str, inbox: Inbox, keep_latest: bool = False) -> None:
        """Hand every sample on ``key`` (a key expression, wildcards allowed) to ``inbox``."""

        def on_sample(sample: zenoh.Sample) -> None:
            inbox.put(InboxItem("sample", str(sample.key_expr), sample.payload.to_bytes()), keep_latest)

        self._entities.append(self.session.declare_subscriber(key, on_sample))

    def subscribe(self, topic: Topic, robot: str | None, inbox: Inbox) -> str:
        """Subscribe to ``topic`` of ``robot`` (None: every robot); returns the key expression."""
        key = topic.key(robot) if robot is not None else topic.key_any_robot()
        self.subscribe_raw(key, inbox, keep_latest=topic.delivery.keep_latest)
        return key

    # -- queries -----------------------------------------------------------------------------
    def serve(self, queryable: Queryable, robot: str, inbox: Inbox,
              inline: Callable[[InboxItem], bool] | None = None) -> str:
        """Declare ``queryable`` on ``robot``; each query is handed to ``inbox``.

        Args:
            queryable: What to serve.
            robot: Whose.
            inbox: Where queries go.
            inline: Offered each query first, on the callback's thread; it returns True if it
                answered the query there, False to have it queued to ``inbox`` instead.
        """
        key = queryable.key(robot)

        def on_query(query: zenoh.Query) -> None:
            payload = query.payload
            item = InboxItem("query", key, payload.to_bytes() if payload is not None else b"", query=query)
            if inline is None or not inline(item):
                inbox.put(item)

        self._entities.append(self.session.declare_queryable(key, on_query, complete=True))
        return key

    def make_request(self, item: InboxItem, queryable: Queryable) -> tuple[Request, DecodeError | None]:
        """Decode a received query into a :class:`Request` (and the decode error, if any)."""
        query = item.query
        params = query.parameters
        want_json = bool(params) and "format=json" in str(params)
        env = msg = None
        err: DecodeError | None = None
        if item.payload:
            try:
                env, msg = decode(item.payload, expect=queryable.request)
            except DecodeError as exc:
                err = exc
        else:
            try:
                msg = queryable.request()  # an empty query is the request with all defaults
            except ValueError:
                err = DecodeError("invalid", f"{queryable.request.KIND} needs a payload")
        return Request(item.key, env, msg, want_json, query, self, queryable.reply), err

    def query(
        self,
        queryable: Queryable,
        robot: str,
        request: Message,
        timeout: float = 2.0,
    ) -> Message:
        """Ask ``queryable`` on ``robot`` and return its decoded reply.

        Raises:
            QueryError: no replier, timeout, an error reply, or a reply that does not decode.
        """
        seq = next(self._seq)
        payload = encode(request, src=self.name, seq=seq, corr=f"{self._corr_prefix}{seq:08x}")
        replies = self.session.get(
            queryable.key(robot), payload=payload, encoding=encoding_for(type(request)), timeout=timeout
        )
        for reply in replies:
            ok = reply.ok  # each access builds a new Python object
            if ok is not None:
                try:
                    _, msg = decode(ok.payload.to_bytes(), expect=queryable.reply)
                except DecodeError as exc:
                    raise QueryError("bad_reply", str(exc)) from None
                return msg
            raw = reply.err.payload.to_bytes()
            if raw == b"Timeout":
                raise QueryError("timeout", f"{queryable.key(robot)} did not answer in {timeout} s")
            try:
                _, err = decode(raw, expect=ErrorReply)
            except DecodeError:
                raise QueryError("bad_reply", f"undecodable error reply {raw[:80]!r}") from None
            raise QueryError(err.code, err.message)
        raise QueryError("no_reply", f"nothing serves {queryable.key(robot)}")

    # -- liveliness --------------------------------------------------------------------------
    def declare_token(self, key: str) -> None:
        """Declare a liveliness token (gone when the session closes or the process dies)."""
        self._entities.append(self.session.liveliness().declare_token(key))

    def watch_liveliness(self, pattern: str, inbox: Inbox) -> None:
        """Hand every token appearing or vanishing under ``pattern`` to ``inbox`` (with history)."""

        def on_change(sample: zenoh.Sample) -> None:
            alive = sample.kind == zenoh.SampleKind.PUT
            inbox.put(InboxItem("liveliness", str(sample.key_expr), alive=alive))

        self._entities.append(self.session.liveliness().declare_subscriber(pattern, on_change, history=True))

    def alive(self, pattern: str, timeout: float = 1.0) -> list[str]:
        """Keys of the liveliness tokens alive under ``pattern`` now."""
        return sorted(
            str(r.ok.key_expr) for r in self.session.liveliness().get(pattern, timeout=timeout) if r.ok is not None
        )
