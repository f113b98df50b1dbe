"""Message base class, the (kind, version) registry and the msgpack envelope codec.

Every message on the bus is a msgpack map::

    {"kind": "vision.card_event", "v": 1, "src": "vision", "seq": 42,
     "ts_ns": 1700000000000000000, "corr": None, "data": {...}}

so any Zenoh client that knows msgpack can read it without our code. ``data`` holds only
msgpack-native values (int, float, str, bytes, bool, None, list, dict).
"""

from __future__ import annotations

import math
import time
from dataclasses import dataclass
from typing import Any, ClassVar, NamedTuple, TypeVar

import msgpack
from pydantic import BaseModel, ConfigDict, ValidationError

from common.messages.fields import PlainValueError

ENVELOPE_FIELDS = ("kind", "v", "src", "seq", "ts_ns", "corr", "data")
_ENVELOPE_KEYS = frozenset(ENVELOPE_FIELDS)
MAX_PAYLOAD_BYTES = 8 * 1024 * 1024
"""Payloads larger than this are rejected before decoding (a camera frame is well below it)."""
MAX_SRC_CHARS = 64
"""Longest ``src`` (a service or tool name) in an envelope."""
MAX_CORR_CHARS = 128
"""Longest ``corr`` (a correlation id) in an envelope."""
MAX_DETAIL_CHARS = 500
"""Longest :attr:`DecodeError.detail` (it is logged, counted and sent back in error replies)."""
_MAX_UINT64 = 2**64 - 1


class Message(BaseModel):
    """Base of every bus message: frozen, no unknown fields, no NaN or infinity.

    Subclasses set the class variables ``KIND`` (a stable dotted name, never an import path)
    and ``VERSION`` (an int bumped on any change other than adding an optional field), and are
    registered with :func:`register`. Every field is bounded (a string's length, a list's
    items, a number's range), preferably with the shared types of :mod:`common.messages.fields`.
    """

    model_config = ConfigDict(frozen=True, extra="forbid", allow_inf_nan=False)

    KIND: ClassVar[str] = ""
    VERSION: ClassVar[int] = 0


M = TypeVar("M", bound=type[Message])

_REGISTRY: dict[tuple[str, int], type[Message]] = {}


def register(cls: M) -> M:
    """Class decorator adding a message model to the registry; duplicates are an error."""
    key = (cls.KIND, cls.VERSION)
    if not cls.KIND or cls.VERSION < 1:
        raise TypeError(f"{cls.__name__} must set KIND and VERSION >= 1")
    if key in _REGISTRY and _REGISTRY[key] is not cls:
        raise TypeError(f"message kind {cls.KIND!r} v{cls.VERSION} is registered twice")
    _REGISTRY[key] = cls
    return cls


def registry() -> dict[tuple[str, int], type[Message]]:
    """A read-only view (a copy) of every registered ``(kind, version) -> model``."""
    return dict(_REGISTRY)


def lookup(kind: str, version: int) -> type[Message] | None:
    """The model registered for ``(kind, version)``, or None."""
    return _REGISTRY.get((kind, version))


class DecodeError(ValueError):
    """A payload that is not a valid message of the expected kind.

    Attributes:
        reason: A short machine-readable category (``malformed``, ``not_envelope``,
            ``unknown_kind``, ``wrong_kind``, ``unsupported_version``, ``invalid``, ``too_large``),
            used as a counter name in service status.
    """

    def __init__(self, reason: str, detail: str) -> None:
        super().__init__(f"{reason}: {detail}")
        self.reason = reason
        self.detail = detail


class Envelope(NamedTuple):
    """The envelope around a message: who sent it, when, in answer to what (immutable; a named
    tuple because one is built for every message received, and a tuple is the cheapest)."""

    kind: str
    v: int
    src: str
    seq: int
    ts_ns: int
    corr: str | None


def now_ns() -> int:
    """Wall-clock time in int nanoseconds, the timestamp unit of every message."""
    return time.time_ns()


def encode(msg: Message, *, src: str, seq: int, corr: str | None = None, ts_ns: int | None = None) -> bytes:
    """Pack ``msg`` into its msgpack envelope."""
    compiled = _codec_for(type(msg)) is not None
    envelope = {
        "kind": msg.KIND,
        "v": msg.VERSION,
        "src": src,
        "seq": seq,
        "ts_ns": now_ns() if ts_ns is None else ts_ns,
        "corr": corr,
        # A compiled model's fields are plain values already; otherwise model_dump(mode="python")
        # without its wrapper: keeps bytes as bytes (mode="json" fails on binary payloads).
        "data": msg.__dict__ if compiled else msg.__pydantic_serializer__.to_python(msg),
    }
    if compiled:
        try:
            return _encode_envelope(envelope)
        except TypeError:  # an envelope argument msgspec will not pack (a str subclass): as before
            pass
    return msgpack.packb(envelope, use_bin_type=True)


def _unpack(raw: bytes) -> dict[str, Any]:
    if len(raw) > MAX_PAYLOAD_BYTES:
        raise DecodeError("too_large", f"{len(raw)} bytes exceeds {MAX_PAYLOAD_BYTES}")
    try:
        obj = msgpack.unpackb(raw, raw=False, strict_map_key=True)
    except msgpack.ExtraData as exc:
        raise DecodeError("malformed", f"trailing bytes after the envelope ({exc})") from None
    except (ValueError, msgpack.UnpackException, TypeError) as exc:
        raise DecodeError("malformed", f"not msgpack ({type(exc).__name__}: {exc})") from None
    if type(obj) is not dict:
        raise DecodeError("not_envelope", f"expected a map, got {type(obj).__name__}")
    if not obj.keys() >= _ENVELOPE_KEYS:
        raise DecodeError("not_envelope", f"missing envelope fields {[f for f in ENVELOPE_FIELDS if f not in obj]}")
    return obj


def decode_envelope(raw: bytes) -> tuple[Envelope, dict[str, Any]]:
    """Unpack the envelope only; returns it with the undecoded ``data`` map."""
    obj = _unpack(raw)
    kind, v, src, seq, ts_ns, corr, data = obj["kind"], obj["v"], obj["src"], obj["seq"], obj["ts_ns"], obj["corr"], obj["data"]
    # Fast path: exact types (msgpack gives exactly str, int, dict; never bool for an int here).
    if (type(kind) is str and type(v) is int and type(src) is str and type(seq) is int and type(ts_ns) is int
            and type(data) is dict and 0 <= seq <= _MAX_UINT64 and 0 <= ts_ns <= _MAX_UINT64
            and len(src) <= MAX_SRC_CHARS and (corr is None or (type(corr) is str and len(corr) <= MAX_CORR_CHARS))):
        return Envelope(kind, v, src, seq, ts_ns, corr), data
    # Slow path: say exactly what is wrong.
    if not isinstance(kind, str) or not isinstance(v, int) or isinstance(v, bool):
        raise DecodeError("not_envelope", "kind must be a string and v an integer")
    if not isinstance(src, str) or not isinstance(seq, int) or not isinstance(ts_ns, int):
        raise DecodeError("not_envelope", "src must be a string, seq and ts_ns integers")
    if any(isinstance(x, bool) or not 0 <= x <= _MAX_UINT64 for x in (seq, ts_ns)):
        raise DecodeError("not_envelope", f"seq and ts_ns must be non-negative integers (got {seq!r}, {ts_ns!r})")
    if len(src) > MAX_SRC_CHARS:
        raise DecodeError("not_envelope", f"src has {len(src)} characters (at most {MAX_SRC_CHARS})")
    if corr is not None and not isinstance(corr, str):
        raise DecodeError("not_envelope", "corr must be a string or nil")
    if corr is not None and len(corr) > MAX_CORR_CHARS:
        raise DecodeError("not_envelope", f"corr has {len(corr)} characters (at most {MAX_CORR_CHARS})")
    if not isinstance(obj["data"], dict):
        raise DecodeError("not_envelope", "data must be a map")
    return Envelope(kind, v, src, seq, ts_ns, corr), obj["data"]


def decode(raw: bytes, expect: type[Message] | None = None, *, compiled: bool = True) -> tuple[Envelope, Message]:
    """Decode and validate a message.

    Args:
        raw: The payload bytes.
        expect: If given, the message must be of this model's kind (any registered version).
        compiled: Try ``expect``'s compiled codec first (:mod:`common.messages.compiled`); False
            takes the pydantic path only, which gives the same result (for comparisons).

    Raises:
        DecodeError: naming what was wrong.
    """
    if compiled and expect is not None:
        codec = _codec_for(expect)
        if codec is not None:
            done = codec.decode(raw)
            if done is not None:
                return done
    env, data = decode_envelope(raw)  # the pydantic path: everything else, and every error
    if expect is not None and env.kind != expect.KIND:
        raise DecodeError("wrong_kind", f"expected {expect.KIND!r}, got {env.kind!r}")
    model = lookup(env.kind, env.v)
    if model is None:
        known = sorted(v for (k, v) in _REGISTRY if k == env.kind)
        if known:
            raise DecodeError("unsupported_version", f"{env.kind!r} v{env.v} (supported: {known})")
        raise DecodeError("unknown_kind", f"no message kind {env.kind!r}")
    try:
        msg = model.__pydantic_validator__.validate_python(data)  # model_validate, minus a wrapper
    except ValidationError as exc:
        raise DecodeError("invalid", f"{env.kind} v{env.v}: {describe_validation_error(exc, data)}") from None
    return env, msg


_TYPE_MISMATCH = ("_type", "_parsing", "int_from_float", "missing", "extra_forbidden")


def _field_path(loc: tuple[Any, ...], data: Any) -> tuple[str, Any]:
    """The dotted path of ``loc`` inside ``data`` without pydantic's union-branch tags, and the
    value found there (``...`` when the path leaves the data, e.g. a missing field)."""
    parts: list[str] = []
    node: Any = data
    for step in loc:
        if isinstance(node, dict) and step in node:
            node = node[step]
        elif isinstance(node, list) and isinstance(step, int) and 0 <= step < len(node):
            node = node[step]
        elif node is not ... and not isinstance(node, (dict, list)):
            continue  # a union branch's tag (``str``, ``constrained-int``): no step in the data
        elif isinstance(step, str) and ("[" in step or step.startswith(("constrained-", "function-"))):
            continue
        else:
            node = ...  # a missing field, or below one
        text = str(step)
        parts.append(text if len(text) <= 40 else f"{text[:16]}...({len(text)} characters)")
    return ".".join(parts) or "(root)", node


def _shown(value: Any) -> str:
    if value is ...:
        return ""
    if isinstance(value, (str, bytes)) and len(value) > 40:
        return f" (got a {type(value).__name__} of {len(value)})"
    if isinstance(value, (list, dict)):
        return f" (got a {type(value).__name__} of {len(value)})"
    text = repr(value)
    return f" (got {text[:40]}{'...' if len(text) > 40 else ''})"


def describe_validation_error(exc: ValidationError, data: Any) -> str:
    """One line naming the first wrong field (its path in ``data``), what was wrong with it and
    the value found there; with the number of further errors. Used for :class:`DecodeError`."""
    errors = exc.errors(include_url=False)
    located = [(_field_path(tuple(e["loc"]), data), e) for e in errors]
    where, value = located[0][0]
    same = [e for (w, _), e in located if w == where]
    # A union reports one error per branch: prefer one that is not a plain type mismatch.
    best = next((e for e in same if not any(t in e["type"] for t in _TYPE_MISMATCH)), None)
    inner = (best or {}).get("ctx", {}).get("error")
    if isinstance(inner, PlainValueError):
        # Inside a free JSON-like value: the checker names the path below the field.
        if inner.path:
            where = f"{where}.{inner.path}" if not inner.path.startswith("[") else f"{where}{inner.path}"
        text = f"{where}: {inner.problem}"
    else:
        msg = best["msg"] if best is not None else " or ".join(dict.fromkeys(e["msg"] for e in same))
        text = f"{where}: {msg.removeprefix('Value error, ')}{_shown(value)}"
    others = len({w for (w, _), _e in located} - {located[0][0][0]})
    if others:
        text += f"; and {others} more field{'s' if others > 1 else ''}"
    return text if len(text) <= MAX_DETAIL_CHARS else text[: MAX_DETAIL_CHARS - 3] + "..."


def is_finite(x: float) -> bool:
    """True for a finite float (helper for validators of sensor values)."""
    return math.isfinite(x)


# At the end: the compiled codec is built from the names above.
from common.messages.compiled import codec_for as _codec_for  # noqa: E402
from common.messages.compiled import encode_envelope as _encode_envelope  # noqa: E402
