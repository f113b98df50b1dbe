"""Heart-rate recordings: the JSON-lines format the service writes, and CSV from elsewhere.

**JSON lines** (``record_to`` writes these; ``docs/physio.md`` has examples). One object per
line, each with a ``type``:

- ``header``: starts a session: ``format`` (``"brian.physio.recording"``), ``version``,
  ``source``, ``created`` (UTC, ISO 8601) and ``pipeline`` (the pipeline settings in force).
  Version 2 (written since session 9) always has ``pipeline`` and names ``pipeline.baseline``;
  version 1 settings without it were recorded before the modes, and are read as ``fixed`` (version
  1 was also written, with the mode, for a while after the modes came). A header
  without a version (hand-written) is version 1; a newer version than :data:`VERSION`, or
  another ``format``, fails at configure;
- inputs, in the order the pipeline got them: ``reading`` (``t_ns``, ``bpm``, ``contact``),
  ``tick`` (``t_ns``) and ``game_started`` (``t_ns``);
- outputs: ``sample`` and ``sensor``, the published timeline
  (:mod:`services.physio.timeline`), so a replay can be checked against it.

Hand-written or converted files may leave ``type`` out (a row with ``event`` is that event,
any other row a reading) and give time as ``t_s`` (decimal seconds) instead of ``t_ns``.

**CSV**: a header row naming the columns ``t_s`` or ``t_ns``, ``bpm`` (empty: a dropout),
optionally ``contact`` (1/0, true/false; empty: not reported) and ``event`` (``game_started``
or ``tick``; the row is then that event). Other columns are ignored.

A row that cannot be used is kept as a :class:`RowError` with its line number and a reason
(``replay.malformed``, ``replay.bad_time``, ``replay.not_numeric``, ``replay.bad_flag``,
``replay.unknown_type``); the rest of the file still plays. A row whose time is more than
:data:`~services.physio.pipeline_config.MAX_GAP_S` (an hour) away from both the row before and
the row after it, on the same side, is a ``replay.bad_time`` too: its neighbours agree with each
other, so it is a typo or a clock glitch, and played it would send the pipeline's clock far
ahead and make every later row out of order. A jump that the following rows share is a pause
(see the pipeline's long gaps).
"""

from __future__ import annotations

import csv
import datetime as _dt
import io
import json
import logging
import re
from dataclasses import dataclass, field
from decimal import ROUND_HALF_EVEN, Decimal, InvalidOperation
from pathlib import Path
from typing import Any, Literal, TextIO

from pydantic import ValidationError

from common.config import ConfigError
from services.physio.pipeline_config import MAX_GAP_S, PipelineConfig
from services.physio.timeline import Entry, InputKind, entry_from_dict, entry_to_dict

__all__ = ["FORMAT", "VERSION", "Item", "Recorder", "Recording", "RowError", "read_recording", "session_path"]

log = logging.getLogger(__name__)

FORMAT = "brian.physio.recording"
VERSION = 2
"""The newest header version: what :class:`Recorder` writes; :func:`read_recording` reads 1 to it."""
_NS = Decimal(1_000_000_000)
_INT = re.compile(r"[-+]?\d+")
_TRUE = frozenset({"1", "true", "t", "yes", "y"})
_FALSE = frozenset({"0", "false", "f", "no", "n"})
_EVENTS: frozenset[str] = frozenset({"tick", "game_started"})


@dataclass(frozen=True, slots=True)
class Item:
    """One pipeline call from a recording.

    Attributes:
        kind: ``"reading"``, ``"tick"`` or ``"game_started"``.
        t_ns: Pipeline time in nanoseconds.
        bpm: The reading's value (None: a dropout).
        contact: The reading's skin-contact flag, None if not reported.
        line: Line number in the file (1-based).
    """

    kind: InputKind
    t_ns: int
    bpm: float | int | None = None
    contact: bool | None = None
    line: int = 0


@dataclass(frozen=True, slots=True)
class RowError:
    """A row that could not be used.

    Attributes:
        line: Line number in the file (1-based).
        reason: ``"replay.<what>"``.
        message: What was wrong.
    """

    line: int
    reason: str
    message: str


@dataclass
class Recording:
    """One session of a recording file.

    Attributes:
        path: The file.
        items: Its inputs, in file order.
        outputs: Its recorded timeline (JSON lines written by the service), else empty.
        errors: Rows that could not be used.
        pipeline: The pipeline settings from its header, if any.
        header: The header as written.
    """

    path: Path
    items: list[Item] = field(default_factory=list)
    outputs: list[Entry] = field(default_factory=list)
    errors: list[RowError] = field(default_factory=list)
    pipeline: PipelineConfig | None = None
    header: dict[str, Any] = field(default_factory=dict)


class _RowProblem(Exception):
    def __init__(self, reason: str, message: str) -> None:
        super().__init__(message)
        self.reason = reason


def _time_from(row: dict[str, Any]) -> int:
    if row.get("t_ns") not in (None, ""):
        v = row["t_ns"]
        if isinstance(v, bool) or not (isinstance(v, int) or (isinstance(v, str) and _INT.fullmatch(v.strip()))):
            raise _RowProblem("replay.bad_time", f"t_ns {v!r} is not an integer number of nanoseconds")
        return int(v)
    if row.get("t_s") not in (None, ""):
        v = row["t_s"]
        if isinstance(v, bool) or not isinstance(v, (int, float, str)):
            raise _RowProblem("replay.bad_time", f"t_s {v!r} is not a number of seconds")
        try:
            # Decimal of the text (or of the float's shortest repr) makes "0.1" exactly 100 ms.
            seconds = Decimal(v.strip() if isinstance(v, str) else repr(v))
        except InvalidOperation:
            raise _RowProblem("replay.bad_time", f"t_s {v!r} is not a number of seconds") from None
        if not seconds.is_finite():
            raise _RowProblem("replay.bad_time", f"t_s {v!r} is not finite")
        return int((seconds * _NS).to_integral_value(ROUND_HALF_EVEN))
    raise _RowProblem("replay.bad_time", "row has no time (t_ns or t_s)")


def _bpm_from(v: Any) -> float | int | None:
    if v is None or v == "":
        return None
    if isinstance(v, bool):
        raise _RowProblem("replay.not_numeric", f"bpm {v!r} is not a number")
    if isinstance(v, (int, float)):
        return v
    if isinstance(v, str):
        try:
            return float(v.strip()) if not _INT.fullmatch(v.strip()) else int(v.strip())
        except ValueError:
            pass
    raise _RowProblem("replay.not_numeric", f"bpm {v!r} is not a number")


def _contact_from(v: Any) -> bool | None:
    if v is None or v == "":
        return None
    if isinstance(v, bool):
        return v
    word = str(v).strip().lower()
    if word in _TRUE:
        return True
    if word in _FALSE:
        return False
    raise _RowProblem("replay.bad_flag", f"contact {v!r} is not a yes/no flag")


def _kind_from(row: dict[str, Any]) -> str:
    if row.get("type") is not None:
        field_name, kind = "type", row["type"]
    elif row.get("event") not in (None, ""):
        field_name, kind = "event", row["event"]
    else:
        return "reading"
    if not isinstance(kind, str):
        raise _RowProblem("replay.unknown_type", f"{field_name} {kind!r} is not a row type "
                                                 f"(expected reading, tick or game_started)")
    return kind


def _item_from(row: dict[str, Any], line: int) -> Item:
    kind = _kind_from(row)
    if kind == "reading":
        return Item("reading", _time_from(row), _bpm_from(row.get("bpm")), _contact_from(row.get("contact")), line)
    if kind in _EVENTS:
        return Item(kind, _time_from(row), line=line)  # type: ignore[arg-type]
    raise _RowProblem("replay.unknown_type", f"unknown row type {kind!r} (expected reading, tick or game_started)")


def _read_jsonl(text: TextIO, rec: Recording, session: int) -> None:
    rows: list[tuple[int, dict[str, Any] | RowError]] = []
    for number, raw in enumerate(text.read().splitlines(), start=1):
        if not raw.strip():
            continue
        try:
            row = json.loads(raw)
        except json.JSONDecodeError as exc:
            rows.append((number, RowError(number, "replay.malformed", f"not JSON: {exc.msg} at column {exc.colno}")))
            continue
        if not isinstance(row, dict):
            rows.append((number, RowError(number, "replay.malformed", f"a row is an object, got {type(row).__name__}")))
            continue
        rows.append((number, row))
    headers = sum(1 for _, r in rows if isinstance(r, dict) and r.get("type") == "header")
    wanted = 0
    if headers:
        wanted = session if session > 0 else headers + session + 1
        if not 1 <= wanted <= headers:
            raise ConfigError(f"{rec.path}: has {headers} session(s); session {session} does not exist")
    current = 0
    for number, row in rows:
        if isinstance(row, dict) and row.get("type") == "header":
            current += 1
            if current == wanted:
                version = _header_version(rec.path, number, row)
                rec.header = row
                rec.pipeline = _pipeline_from(rec.path, number, row.get("pipeline"), version)
            continue
        if current != wanted:
            continue
        if isinstance(row, RowError):
            rec.errors.append(row)
        elif row.get("type") in ("sample", "sensor"):
            try:
                rec.outputs.append(entry_from_dict(row))
            except ValueError as exc:
                rec.errors.append(RowError(number, "replay.malformed", str(exc)))
        else:
            try:
                rec.items.append(_item_from(row, number))
            except _RowProblem as exc:
                rec.errors.append(RowError(number, exc.reason, str(exc)))


def _header_version(path: Path, line: int, header: dict[str, Any]) -> int:
    fmt = header.get("format", FORMAT)
    if fmt != FORMAT:
        raise ConfigError(f"{path}:{line}: the header's format is {fmt!r}, not {FORMAT}")
    version = header.get("version", 1)
    if not isinstance(version, int) or isinstance(version, bool):
        raise ConfigError(f"{path}:{line}: the header's version must be an integer, got {version!r}")
    if not 1 <= version <= VERSION:
        raise ConfigError(f"{path}:{line}: recorded in version {version} of {FORMAT}; this code reads versions "
                          f"1-{VERSION} (a newer Brian wrote it, or the header is damaged)")
    return version


def _pipeline_from(path: Path, line: int, data: Any, version: int) -> PipelineConfig | None:
    if data is None:
        if version >= 2:
            raise ConfigError(f"{path}:{line}: a version-{version} header must hold its pipeline settings")
        return None
    if isinstance(data, dict) and "baseline" not in data:
        if version >= 2:
            raise ConfigError(f"{path}:{line}: a version-{version} header's pipeline settings must name their "
                              "baseline mode (pipeline.baseline: tracking or fixed)")
        # Recorded before the baseline had modes: it was fixed, whatever the default is now.
        data = {**data, "baseline": "fixed"}
    try:
        return PipelineConfig.model_validate(data)
    except ValidationError as exc:
        raise ConfigError(f"{path}:{line}: the header's pipeline settings are invalid: {exc}") from None


def _read_csv(text: TextIO, rec: Recording) -> None:
    reader = csv.DictReader(text)
    columns = set(reader.fieldnames or [])
    if not columns & {"t_s", "t_ns"}:
        raise ConfigError(f"{rec.path}: a CSV recording needs a header row with a t_s or t_ns column, "
                          f"got {sorted(columns) or 'no header'}")
    if "bpm" not in columns and "event" not in columns:
        raise ConfigError(f"{rec.path}: a CSV recording needs a bpm column, got {sorted(columns)}")
    for row in reader:
        number = reader.line_num
        if None in row:  # more cells than header names
            rec.errors.append(RowError(number, "replay.malformed", f"{len(row[None]) + len(columns)} cells for "
                                                                   f"{len(columns)} columns"))
            continue
        if all(v in (None, "") for v in row.values()):
            continue
        cells = {k: (v.strip() if isinstance(v, str) else v) for k, v in row.items()}
        if cells.get("event"):
            cells["type"] = cells["event"]
        try:
            rec.items.append(_item_from(cells, number))
        except _RowProblem as exc:
            rec.errors.append(RowError(number, exc.reason, str(exc)))


def _drop_far_times(rec: Recording) -> None:
    """Turn each row whose time is more than ``MAX_GAP_S`` from both neighbouring rows, on the
    same side, into a ``replay.bad_time`` error: the rows around it agree with each other, so it
    is a typo or a clock glitch, not a pause (which the rows after it would share). A first row
    more than ``MAX_GAP_S`` after the second, or a last row as far before the one before it, is
    one too."""
    items, far_ns = rec.items, round(MAX_GAP_S * 1e9)
    kept: list[Item] = []
    for k, item in enumerate(items):
        # The first and last rows have one neighbour: a pause cannot be told from a typo there,
        # but a time far *out of order* with it can (a first row stamped far ahead would make
        # every later row out of order, and the whole recording would be lost).
        if k == 0 and len(items) > 1 and item.t_ns - items[1].t_ns > far_ns or \
                k == len(items) - 1 and k > 0 and items[k - 1].t_ns - item.t_ns > far_ns:
            other = items[1] if k == 0 else items[k - 1]
            rec.errors.append(RowError(item.line, "replay.bad_time", (
                f"time {_seconds(item.t_ns)} s is {_gap(item.t_ns - other.t_ns)} line {other.line}, out of order "
                f"by over {MAX_GAP_S:g} s; row not played")))
            continue
        if 0 < k < len(items) - 1:
            prev, nxt = items[k - 1], items[k + 1]
            since, until = item.t_ns - prev.t_ns, item.t_ns - nxt.t_ns
            if min(since, until) > far_ns or max(since, until) < -far_ns:
                rec.errors.append(RowError(item.line, "replay.bad_time", (
                    f"time {_seconds(item.t_ns)} s is {_gap(since)} line {prev.line} and {_gap(until)} line "
                    f"{nxt.line}: a jump of over {MAX_GAP_S:g} s that neither neighbour shares; row not played")))
                continue
        kept.append(item)
    if len(kept) < len(items):
        rec.items = kept
        rec.errors.sort(key=lambda e: e.line)


def _seconds(ns: int) -> str:
    return format((Decimal(ns) / _NS).normalize(), "f")


def _gap(ns: int) -> str:
    return f"{_seconds(abs(ns))} s {'after' if ns > 0 else 'before'}"


def read_recording(path: str | Path, fmt: Literal["auto", "csv", "jsonl"] = "auto", session: int = 1) -> Recording:
    """Read one session of a recording.

    Args:
        path: The file.
        fmt: ``"csv"``, ``"jsonl"``, or ``"auto"`` (``.csv`` is CSV, anything else JSON lines).
        session: For a file with several sessions (several headers): which one, 1-based;
            negative counts from the end (-1 is the last).

    Returns:
        The session's inputs, recorded outputs and unusable rows.

    Raises:
        ConfigError: If the file cannot be read, is not a recording at all (a CSV without a
            time column), holds no usable row, or has no such session.
    """
    path = Path(path)
    rec = Recording(path)
    try:
        text = path.read_text(encoding="utf-8")
    except (OSError, UnicodeDecodeError) as exc:
        raise ConfigError(f"cannot read recording {path}: {exc}") from None
    kind = fmt if fmt != "auto" else ("csv" if path.suffix.lower() == ".csv" else "jsonl")
    if kind == "csv":
        _read_csv(io.StringIO(text, newline=""), rec)
    else:
        _read_jsonl(io.StringIO(text), rec, session)
    _drop_far_times(rec)
    if not rec.items:
        problems = f"; first problem: line {rec.errors[0].line}: {rec.errors[0].message}" if rec.errors else ""
        raise ConfigError(f"recording {path} holds no usable reading{problems}")
    return rec


def session_path(template: str | Path, now: _dt.datetime | None = None) -> Path:
    """``record_to`` with ``{time}`` replaced by the UTC start time (``20250101T120000Z``)."""
    stamp = (now or _dt.datetime.now(_dt.timezone.utc)).strftime("%Y%m%dT%H%M%SZ")
    return Path(str(template).replace("{time}", stamp))


class Recorder:
    """Writes a session of pipeline inputs and outputs as JSON lines (appending to the file).

    A failure to write (disk full, a path that went away) is logged once and ends the
    recording; the service goes on.

    Args:
        path: The file; created with its folders if missing.
        source: Name of the source, for the header.
        pipeline: The pipeline settings in force, for the header.
        flush_every: Flush after this many lines (and on close).
    """

    def __init__(self, path: Path, source: str, pipeline: PipelineConfig, flush_every: int = 50) -> None:
        self.path = path
        self._source = source
        self._pipeline = pipeline
        self._flush_every = flush_every
        self._file: TextIO | None = None
        self._pending = 0
        self.lines = 0
        self.failed: str | None = None

    def open(self) -> None:
        """Open the file and write the session header.

        Raises:
            OSError: If the file cannot be opened (the caller decides what that means).
        """
        self.path.parent.mkdir(parents=True, exist_ok=True)
        self._file = self.path.open("a", encoding="utf-8")
        created = _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds")
        self._write({"type": "header", "format": FORMAT, "version": VERSION, "source": self._source,
                     "created": created, "pipeline": self._pipeline.model_dump(mode="json")})

    def input(self, kind: InputKind, t_ns: int, bpm: object = None, contact: bool | None = None) -> None:
        """Record one pipeline call."""
        if kind == "reading":
            value = bpm if bpm is None or isinstance(bpm, (int, float)) and not isinstance(bpm, bool) else str(bpm)
            self._write({"type": "reading", "t_ns": t_ns, "bpm": value, "contact": contact})
        else:
            self._write({"type": kind, "t_ns": t_ns})

    def outputs(self, entries: list[Entry]) -> None:
        """Record the entries one call produced."""
        for e in entries:
            self._write(entry_to_dict(e))

    def close(self) -> None:
        """Flush and close (idempotent)."""
        if self._file is not None:
            try:
                self._file.close()
            except OSError as exc:
                self._fail(exc)
            self._file = None

    def _write(self, row: dict[str, Any]) -> None:
        if self._file is None:
            return
        try:
            # NaN/inf readings are written as strings: JSON has no such numbers.
            self._file.write(json.dumps(row, allow_nan=False, default=str) + "\n")
        except ValueError:
            self._file.write(json.dumps({k: (str(v) if isinstance(v, float) else v) for k, v in row.items()}) + "\n")
        except OSError as exc:
            self._fail(exc)
            return
        self.lines += 1
        self._pending += 1
        if self._pending >= self._flush_every:
            self._pending = 0
            try:
                self._file.flush()
            except OSError as exc:
                self._fail(exc)

    def _fail(self, exc: OSError) -> None:
        self.failed = f"{type(exc).__name__}: {exc}"
        log.error("physio: recording to %s stopped: %s", self.path, self.failed)
        f, self._file = self._file, None
        if f is not None:
            try:
                f.close()
            except OSError:
                pass
