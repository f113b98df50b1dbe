"""System messages every service speaks: status queries, error replies, echo (diagnostics)."""

from __future__ import annotations

from typing import Annotated

from pydantic import Field

from common.messages.base import Message, register
from common.messages.fields import (
    MAX_DURATION_S,
    MAX_MAP_ITEMS,
    MAX_PATH_CHARS,
    MAX_REASON_CHARS,
    Count,
    Host,
    Key,
    Name,
    Path,
    PlainMap,
    Reason,
    Text,
    TimeNs,
)

MAX_ECHO_BODY_BYTES = 1024 * 1024
"""Largest ``body`` of an echo (benchmarks send ~100 B; the whole payload is capped at 8 MiB)."""
MAX_UPTIME_S = 3650 * MAX_DURATION_S
"""Longest uptime a status reports: ten years."""
MAX_NOTES = 100
"""Most notes in a status."""
MAX_COUNTERS = 4 * MAX_MAP_ITEMS
"""Most counters in a status (one per reason, per kind of input, ...)."""
MAX_NOTE_CHARS = MAX_PATH_CHARS + MAX_REASON_CHARS
"""Longest status note."""
Note = Annotated[str, Field(max_length=MAX_NOTE_CHARS)]
"""One status note: a sentence that may hold a path."""


@register
class StatusRequest(Message):
    """Ask a service for its status (the ``status`` queryable).

    v1: initial.
    """

    KIND = "system.status_request"
    VERSION = 1


@register
class ServiceStatus(Message):
    """A service's self-report: lifecycle, effective config, counters, peers seen alive.

    v1: initial. v2: every field bounded (names 64 characters, backends and notes long enough
    for a path, config values checked all the way down, no negative counters or times).
    """

    KIND = "system.status"
    VERSION = 2

    service: Name
    robot: Name
    host: Host
    pid: int = Field(ge=0, le=2**31 - 1)
    state: Name
    started_ns: TimeNs
    uptime_s: float = Field(ge=0.0, le=MAX_UPTIME_S, allow_inf_nan=False)
    backends: dict[Key, Path] = Field(default_factory=dict, max_length=MAX_MAP_ITEMS)
    config: PlainMap = Field(default_factory=dict)
    counters: dict[Key, Count] = Field(default_factory=dict, max_length=MAX_COUNTERS)
    peers_alive: dict[Key, bool] = Field(default_factory=dict, max_length=MAX_MAP_ITEMS)
    notes: list[Note] = Field(default_factory=list, max_length=MAX_NOTES)


@register
class ErrorReply(Message):
    """The reply to a query that could not be answered (never silence).

    v1: initial. v2: ``code`` at most 256 characters, ``message`` 2,000.
    """

    KIND = "system.error"
    VERSION = 2

    code: Reason
    message: Text


@register
class Echo(Message):
    """A diagnostic payload answered unchanged by the ``echo`` queryable (used by benchmarks).

    v1: initial. v2: ``n`` a non-negative 64-bit integer, ``body`` at most 1 MiB.
    """

    KIND = "system.echo"
    VERSION = 2

    n: Count
    body: Annotated[bytes, Field(max_length=MAX_ECHO_BODY_BYTES)] = b""
