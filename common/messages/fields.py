"""Bounded field types shared by the message models.

Every field of every message has a bound, so that no payload from the bus can carry a value the
system could not have produced: strings and bytes have a maximum length, lists and maps a
maximum number of items (and map keys a maximum length), numbers a finite range, and the free
JSON-like values (a service's effective config, a person's export) are checked all the way
down. A test (``tests/contract/test_bounds.py``) fails on any field without one.

The limits are generous for what the system sends (a name is a few words, a detail a sentence)
and far below what would hurt a service (the whole payload is capped at
:data:`common.messages.base.MAX_PAYLOAD_BYTES` before decoding anyway).

Physical ranges are used where a value has one *and* nothing needs to see a value outside it:
a raw sensor reading (:data:`RawBpm`) keeps a wide range, because the physio pipeline must
still receive impossible readings (negative, 0, 400 bpm) and count them as rejected readings
with their own reason; only garbage far beyond any sensor's scale is refused on the bus.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Union

from pydantic import AllowInfNan, Field, PlainValidator, StrictBool, StrictInt
from typing_extensions import TypeAliasType

# -- limits ----------------------------------------------------------------------------------
MAX_INT64 = 2**63 - 1
"""The largest signed 64-bit integer: the bound of timestamps, counters and sequence numbers."""
MAX_NAME_CHARS = 64
"""Identifiers and names: ids, behaviour, gesture, face and service names, states."""
MAX_KEY_CHARS = 128
"""Keys of maps (counter names such as ``source_rejected.serial.not_numeric``)."""
MAX_REASON_CHARS = 256
"""Short machine- or operator-written reasons (``all pairs found``, ``operator``)."""
MAX_TEXT_CHARS = 2000
"""Free text: details, messages, errors, notes."""
MAX_UTTERANCE_CHARS = 600
"""What the robot or the person says in one utterance."""
MAX_WORD_CHARS = 64
"""One recognised word."""
MAX_PATH_CHARS = 4096
"""A file path (Linux ``PATH_MAX``)."""
MAX_HOST_CHARS = 255
"""A host name (DNS limit)."""
MAX_MAP_ITEMS = 256
"""Entries of a small map (slots, params, values, counters of one kind)."""
MAX_DURATION_S = 86_400.0
"""Longest duration of one action, utterance or game, in (world) seconds: a day."""
MAX_REAL = 1e9
"""Magnitude bound of a unitless real value (a learned value, a reward, a clipped setting)."""
MAX_PLAIN_STR_CHARS = 4096
"""Strings inside free JSON-like values."""
MAX_PLAIN_ITEMS = 100_000
"""Items of a list inside free JSON-like values (a person's export holds up to ~90,000 entries)."""
MAX_PLAIN_KEYS = 1000
"""Keys of a map inside free JSON-like values."""

# -- numbers ---------------------------------------------------------------------------------
TimeNs = Annotated[int, Field(ge=0, le=MAX_INT64)]
"""A timestamp in int nanoseconds (wall or world time), never negative."""
Count = Annotated[int, Field(ge=0, le=MAX_INT64)]
"""A non-negative integer: a counter, a sequence or frame number, a size."""
CellIndex = Annotated[int, Field(ge=0, le=15)]
"""One of the 16 board cells (row * 4 + column)."""
Unit = Annotated[float, AllowInfNan(False), Field(ge=0.0, le=1.0)]
"""A confidence, probability or level in [0, 1]."""
DurationS = Annotated[float, AllowInfNan(False), Field(ge=0.0, le=MAX_DURATION_S)]
"""A duration in (world) seconds, never negative, at most a day."""
Real = Annotated[float, AllowInfNan(False), Field(ge=-MAX_REAL, le=MAX_REAL)]
"""A finite unitless real value of sane magnitude."""
Bpm = Annotated[float, AllowInfNan(False), Field(ge=0.0, le=300.0)]
"""A heart rate the physio pipeline accepted (or a baseline made of them), beats per minute."""
BpmDelta = Annotated[float, AllowInfNan(False), Field(ge=-300.0, le=300.0)]
"""A difference of two :data:`Bpm` values."""
RawBpm = Annotated[float, AllowInfNan(False), Field(ge=-1000.0, le=1000.0)]
"""A raw sensor reading before validation: impossible values (negative, 0, 400) are allowed
through so that the pipeline counts them by reason; only values beyond any sensor's scale fail."""

# -- strings and bytes -----------------------------------------------------------------------
Name = Annotated[str, Field(max_length=MAX_NAME_CHARS)]
"""An identifier or a name (may be empty where the model's default is empty)."""
Key = Annotated[str, Field(max_length=MAX_KEY_CHARS)]
"""A key of a map."""
Reason = Annotated[str, Field(max_length=MAX_REASON_CHARS)]
"""A short reason or code."""
Text = Annotated[str, Field(max_length=MAX_TEXT_CHARS)]
"""Free text (a detail, a message, an error)."""
Spoken = Annotated[str, Field(max_length=MAX_UTTERANCE_CHARS)]
"""One utterance's text."""
Word = Annotated[str, Field(max_length=MAX_WORD_CHARS)]
"""One word."""
Path = Annotated[str, Field(max_length=MAX_PATH_CHARS)]
"""A file path."""
Host = Annotated[str, Field(max_length=MAX_HOST_CHARS)]
"""A host name."""

SlotValue = Union[
    Annotated[str, Field(max_length=MAX_REASON_CHARS)], Annotated[int, Field(ge=-MAX_INT64, le=MAX_INT64)]
]
"""A value of a slot or parameter map: a short string or an integer."""
Slots = Annotated[dict[Key, SlotValue], Field(max_length=MAX_MAP_ITEMS)]
"""A small map of names to short strings or integers (slots, params, a policy state)."""
Values = Annotated[dict[Key, Real], Field(max_length=MAX_MAP_ITEMS)]
"""A small map of names to real values (learned values of a decision)."""

# -- free JSON-like values -------------------------------------------------------------------
MAX_PLAIN_DEPTH = 32
"""Nesting depth of free JSON-like values."""
MAX_PLAIN_REAL = 1e18
"""Magnitude bound of a float inside free JSON-like values."""

_PlainShape = TypeAliasType(
    "PlainValue",
    Union[
        None,
        StrictBool,
        Annotated[StrictInt, Field(ge=-MAX_INT64, le=MAX_INT64)],
        Annotated[float, AllowInfNan(False), Field(ge=-MAX_PLAIN_REAL, le=MAX_PLAIN_REAL)],
        Annotated[str, Field(max_length=MAX_PLAIN_STR_CHARS)],
        Annotated[list["_PlainShape"], Field(max_length=MAX_PLAIN_ITEMS)],  # type: ignore[name-defined]
        Annotated[dict[Key, "_PlainShape"], Field(max_length=MAX_PLAIN_KEYS)],  # type: ignore[name-defined]
    ],
)


class PlainValueError(ValueError):
    """What is wrong inside a free JSON-like value, and where (``path``, relative to the field)."""

    def __init__(self, path: str, problem: str) -> None:
        super().__init__(f"{path or 'the value'}: {problem}")
        self.path = path
        self.problem = problem


def _check_plain(value: Any, where: str = "", depth: int = 0) -> Any:
    """Validate a free JSON-like value, naming the first thing wrong by its path inside it."""
    if depth > MAX_PLAIN_DEPTH:
        raise PlainValueError(where, f"nested deeper than {MAX_PLAIN_DEPTH} levels")
    if value is None or isinstance(value, bool):
        return value
    if isinstance(value, int):
        if not -MAX_INT64 <= value <= MAX_INT64:
            raise PlainValueError(where, "integer outside the signed 64-bit range")
        return value
    if isinstance(value, float):
        if not math.isfinite(value):
            raise PlainValueError(where, f"number is not finite ({value})")
        if not -MAX_PLAIN_REAL <= value <= MAX_PLAIN_REAL:
            raise PlainValueError(where, f"number {value:g} outside [-{MAX_PLAIN_REAL:g}, {MAX_PLAIN_REAL:g}]")
        return value
    if isinstance(value, str):
        if len(value) > MAX_PLAIN_STR_CHARS:
            raise PlainValueError(where, f"string of {len(value)} characters (at most {MAX_PLAIN_STR_CHARS})")
        return value
    if isinstance(value, (list, tuple)):
        if len(value) > MAX_PLAIN_ITEMS:
            raise PlainValueError(where, f"list of {len(value)} items (at most {MAX_PLAIN_ITEMS})")
        return [_check_plain(v, f"{where}[{i}]", depth + 1) for i, v in enumerate(value)]
    if isinstance(value, dict):
        if len(value) > MAX_PLAIN_KEYS:
            raise PlainValueError(where, f"map of {len(value)} keys (at most {MAX_PLAIN_KEYS})")
        out = {}
        for k, v in value.items():
            if not isinstance(k, str) or len(k) > MAX_KEY_CHARS:
                raise PlainValueError(
                    where, f"map key {str(k)[:40]!r} is not a string of at most {MAX_KEY_CHARS} characters")
            out[k] = _check_plain(v, f"{where}.{k}" if where else k, depth + 1)
        return out
    raise PlainValueError(where, f"{type(value).__name__} is not a plain value (nil, bool, int, float, str, list, map)")


def _plain(value: Any) -> Any:
    return _check_plain(value)


def _check_plain_map(value: Any) -> dict[str, Any]:
    if not isinstance(value, dict):
        raise PlainValueError("", f"expected a map, got {type(value).__name__}")
    return _check_plain(value)


PlainValue = Annotated[Any, PlainValidator(_plain, json_schema_input_type=_PlainShape)]
"""A msgpack-native value (nil, bool, int, finite float, str, list, map) with every string, list
and map bounded at every depth (:data:`MAX_PLAIN_STR_CHARS`, :data:`MAX_PLAIN_ITEMS`,
:data:`MAX_PLAIN_KEYS`, :data:`MAX_PLAIN_DEPTH`); for maps whose shape belongs to their producer
(an effective config, game statistics, an export). An error names the path inside the value."""
PlainMap = Annotated[
    dict[str, Any],
    PlainValidator(
        _check_plain_map,
        json_schema_input_type=Annotated[dict[Key, _PlainShape], Field(max_length=MAX_PLAIN_KEYS)],
    ),
]
"""A map of :data:`PlainValue` (at most :data:`MAX_PLAIN_KEYS` keys)."""

__all__ = [
    "MAX_DURATION_S",
    "MAX_HOST_CHARS",
    "MAX_INT64",
    "MAX_KEY_CHARS",
    "MAX_MAP_ITEMS",
    "MAX_NAME_CHARS",
    "MAX_PATH_CHARS",
    "MAX_PLAIN_DEPTH",
    "MAX_PLAIN_ITEMS",
    "MAX_PLAIN_KEYS",
    "MAX_PLAIN_REAL",
    "MAX_PLAIN_STR_CHARS",
    "MAX_REAL",
    "MAX_REASON_CHARS",
    "MAX_TEXT_CHARS",
    "MAX_UTTERANCE_CHARS",
    "MAX_WORD_CHARS",
    "Bpm",
    "BpmDelta",
    "CellIndex",
    "Count",
    "DurationS",
    "Host",
    "Key",
    "Name",
    "Path",
    "PlainMap",
    "PlainValue",
    "PlainValueError",
    "Real",
    "Reason",
    "RawBpm",
    "Slots",
    "Spoken",
    "Text",
    "TimeNs",
    "Unit",
    "Values",
    "Word",
]
