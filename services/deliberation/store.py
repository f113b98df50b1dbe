"""Per-person learned state in one SQLite file: the only state of Brian that must never be lost.

The deliberation service learns a policy per person online. What it learns is a *delta overlay*
on the shared stage-1 MAXQ policy: a set of :class:`Entry` values keyed by (table, node,
state key, child). Alongside them each person has integer counters (games played, explorations,
...), a sequence number ``seq`` bumped by every update, and the hash of the task graph the
values were learned for. Each robot (key prefix) may also have an *active game* recorded, so a
restarted service can resume it.

Durability. :meth:`UserStore.commit_update` is one SQLite transaction and returns only after
``COMMIT``. The file is in WAL mode with ``synchronous=FULL``:

* WAL: a commit appends frames to ``<file>-wal`` and is marked by a commit frame; on the next
  open, frames after the last commit frame are ignored, so a transaction is all-or-nothing.
  Readers in other processes see the last committed state while the writer keeps writing.
* ``synchronous=FULL``: the WAL is fsynced before ``COMMIT`` returns. With ``NORMAL`` (the
  usual WAL setting) a commit is safe against the *process* dying (the data is in the kernel's
  page cache) but the last commits can be rolled back by a power cut or kernel crash; a robot
  on a battery gets unplugged, so that is not acceptable for acknowledged updates. The cost is
  one fsync per update (milliseconds; updates happen at behaviour rate, a few per minute).

What can be lost: SIGKILL (or any crash of the process) at any moment loses at most the
transaction in progress, which was not acknowledged. A power cut loses the same, provided the
storage honours fsync (a disk or SD card that acknowledges writes it only cached can lose
anything; no software on top can fix that). ``PRAGMA fullfsync`` is set for macOS, where plain
fsync does not flush the drive's cache. SQLite fsyncs the directory when it creates the WAL
file; :meth:`UserStore.open` does the same for the database file and any directory it created.

Damage is found on open, not in the middle of a game: a file that is not SQLite, is another
program's SQLite file, has a newer schema, is shorter than its header says (SQLite would read
the missing tail as zeros), fails ``PRAGMA quick_check`` (run before any migration), or can
only be read (SQLite opens a file it may not write read-only, silently; a rolled-back write
probes it) raises :class:`StoreError` naming the file and the problem; nothing is written to a
refused file. An empty (0-byte) file is a new
store, as in SQLite: it is what a kill between creating the file and the first migration leaves.

One writer: the writer holds an advisory ``flock`` on ``<file>.lock`` (named after the file
with symlinks resolved, so every path to it meets the same lock) for as long as it is open, so a second writer (a second deliberation service on the same data directory) is refused
with :class:`StoreError` instead of silently diverging from the first one's in-memory values.
The kernel releases the lock when the process dies, so no stale lock survives a SIGKILL.
Any number of read-only stores (``UserStore(path, readonly=True)``, e.g. an export tool) may
be open at the same time.

Schema (``PRAGMA user_version`` is the version; :data:`MIGRATIONS` is the ordered list of
steps, each run in its own transaction together with the version bump)::

    users        (uid INTEGER PRIMARY KEY, user_id TEXT UNIQUE, seq, created_ns, updated_ns,
                  graph_hash)                                                       -- v1, v2
    entries      (uid -> users ON DELETE CASCADE, tbl, node, key, child, value REAL,
                  PRIMARY KEY (uid, tbl, node, key, child)) WITHOUT ROWID           -- v1
    counters     (uid -> users ON DELETE CASCADE, name, value INTEGER,
                  PRIMARY KEY (uid, name)) WITHOUT ROWID                            -- v1
    active_games (robot TEXT PRIMARY KEY, uid -> users ON DELETE CASCADE, state TEXT (JSON),
                  updated_ns), INDEX active_games_uid (uid)                         -- v3

Entries are clustered by person (the primary key starts with the integer ``uid``), so loading a
person is one range scan, and the user id string is stored once per person, not once per entry.
"""

from __future__ import annotations

import json
import math
import os
import sqlite3
import threading
import time
from collections.abc import Callable, Iterable, Iterator, Sequence
from contextlib import contextmanager
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

try:
    import fcntl
except ImportError:  # pragma: no cover - not POSIX; the single-writer check is then skipped
    fcntl = None  # type: ignore[assignment]

__all__ = [
    "APPLICATION_ID",
    "EXPORT_FORMAT",
    "MAX_USER_ID_CHARS",
    "MIGRATIONS",
    "SCHEMA_VERSION",
    "Entry",
    "StoreError",
    "UserRecord",
    "UserStore",
    "decode_state_key",
    "encode_state_key",
]

APPLICATION_ID = 0x4252_4E55
"""``PRAGMA application_id`` of a Brian user store ("BRNU"): tells our file from other SQLite files."""

MAX_USER_ID_CHARS = 64
"""Longest accepted user id, in characters."""

MAX_NAME_CHARS = 128
"""Longest accepted table, node, child, counter or robot name, in characters."""

MAX_KEY_CHARS = 4096
"""Longest accepted state-key text, in characters."""

EXPORT_FORMAT = "brian.user"
"""The ``format`` field of :meth:`UserStore.export` documents."""

_INT64 = (-(2**63), 2**63 - 1)

# Each step: the statements taking the schema from version i to i + 1 (MIGRATIONS[i]).
# Steps are append-only: a released step is never edited, a change is a new step.
MIGRATIONS: tuple[tuple[str, ...], ...] = (
    # v1: people, their learned values and counters.
    (
        f"PRAGMA application_id = {APPLICATION_ID}",
        """CREATE TABLE users (
            uid        INTEGER PRIMARY KEY,
            user_id    TEXT    NOT NULL UNIQUE,
            seq        INTEGER NOT NULL,
            created_ns INTEGER NOT NULL,
            updated_ns INTEGER NOT NULL
        )""",
        """CREATE TABLE entries (
            uid   INTEGER NOT NULL REFERENCES users(uid) ON DELETE CASCADE,
            tbl   TEXT    NOT NULL,
            node  TEXT    NOT NULL,
            key   TEXT    NOT NULL,
            child TEXT    NOT NULL,
            value REAL    NOT NULL,
            PRIMARY KEY (uid, tbl, node, key, child)
        ) WITHOUT ROWID""",
        """CREATE TABLE counters (
            uid   INTEGER NOT NULL REFERENCES users(uid) ON DELETE CASCADE,
            name  TEXT    NOT NULL,
            value INTEGER NOT NULL,
            PRIMARY KEY (uid, name)
        ) WITHOUT ROWID""",
    ),
    # v2: the task graph the values were learned for (a delta is meaningless on another graph).
    ("ALTER TABLE users ADD COLUMN graph_hash TEXT",),
    # v3: the game each robot is playing, so a restarted service resumes it.
    (
        """CREATE TABLE active_games (
            robot      TEXT    PRIMARY KEY,
            uid        INTEGER NOT NULL REFERENCES users(uid) ON DELETE CASCADE,
            state      TEXT    NOT NULL,
            updated_ns INTEGER NOT NULL
        )""",
        # Without it, deleting a person scans active_games for the cascade.
        "CREATE INDEX active_games_uid ON active_games(uid)",
    ),
)

SCHEMA_VERSION = len(MIGRATIONS)
"""The schema version this code writes (``PRAGMA user_version``)."""


class StoreError(RuntimeError):
    """The store file cannot be used: corrupt, not ours, newer schema, locked, read-only, ..."""


@dataclass(frozen=True, slots=True)
class Entry:
    """One learned value of a person.

    Attributes:
        table: The value table (``"v"``, ``"c"``, ``"c_inside"`` for MAXQ-Q).
        node: The primitive (V entries) or composite task (C entries).
        key: Canonical JSON text of the abstracted state (see :func:`encode_state_key`).
        child: The child task of a C entry; ``""`` for V entries.
        value: The value; finite.
    """

    table: str
    node: str
    key: str
    child: str
    value: float


@dataclass(slots=True)
class UserRecord:
    """Everything stored about one person.

    Attributes:
        user_id: The person's id.
        seq: Number of updates committed for the person (bumped by exactly one per update).
        created_ns: Wall-clock time of the first update (ns since the epoch).
        updated_ns: Wall-clock time of the last update.
        counters: Integer counters (added to by updates).
        entries: The learned values, ordered by (table, node, key, child).
        graph_hash: Hash of the task graph the values were learned for, if recorded.
    """

    user_id: str
    seq: int
    created_ns: int
    updated_ns: int
    counters: dict[str, int] = field(default_factory=dict)
    entries: list[Entry] = field(default_factory=list)
    graph_hash: str | None = None

    def values(self) -> dict[tuple[str, str, str, str], float]:
        """Returns the entries as a mapping ``(table, node, key, child) -> value``."""
        return {(e.table, e.node, e.key, e.child): e.value for e in self.entries}


# -- state keys ----------------------------------------------------------------------------------


def _to_json(key: Any) -> Any:
    if isinstance(key, tuple):
        return [_to_json(item) for item in key]
    if key is None or isinstance(key, (bool, int, float, str)):
        return key
    raise TypeError(f"state key element {key!r} ({type(key).__name__}) has no JSON form")


def _from_json(raw: Any) -> Any:
    if isinstance(raw, list):
        return tuple(_from_json(item) for item in raw)
    return raw


def encode_state_key(key: Any) -> str:
    """Returns the canonical JSON text of a canonical state key (see ``maxq.states``).

    Tuples become arrays; no spaces; non-ASCII kept as is; ``true`` and ``1`` stay distinct.

    Args:
        key: ``int | float | str | bool | None`` or a tuple of keys.

    Raises:
        TypeError: If ``key`` holds another type.
        ValueError: If ``key`` holds a NaN or infinite float.
    """
    return json.dumps(_to_json(key), separators=(",", ":"), ensure_ascii=False, allow_nan=False)


def decode_state_key(text: str) -> Any:
    """Returns the state key written by :func:`encode_state_key` (arrays back to tuples)."""
    return _from_json(json.loads(text))


# -- validation ----------------------------------------------------------------------------------


def _check_text(value: Any, what: str, limit: int, *, empty: bool = False) -> str:
    if not isinstance(value, str):
        raise TypeError(f"{what} must be a str, not {type(value).__name__}")
    if not value and not empty:
        raise ValueError(f"{what} must not be empty")
    if len(value) > limit:
        raise ValueError(f"{what} is {len(value)} characters long; the limit is {limit}: {value[:40]!r}...")
    if "\x00" in value:
        raise ValueError(f"{what} must not contain NUL characters: {value!r}")
    try:
        value.encode("utf-8")
    except UnicodeEncodeError as exc:
        raise ValueError(f"{what} is not valid Unicode text (lone surrogate?): {value!r}") from exc
    return value


def check_user_id(user_id: Any) -> str:
    """``user_id`` if the store can keep it (1 to 64 characters of text, no NUL).

    Raises:
        ValueError, TypeError: naming what is wrong with it.
    """
    return _check_text(user_id, "user id", MAX_USER_ID_CHARS)



def _check_int(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        raise TypeError(f"{what} must be an int, not {type(value).__name__}: {value!r}")
    if not _INT64[0] <= value <= _INT64[1]:
        raise ValueError(f"{what} {value} does not fit in 64 bits")
    return value


def _entry_row(entry: Any, index: int) -> tuple[str, str, str, str, float]:
    if not isinstance(entry, Entry):
        raise TypeError(f"entry {index} is a {type(entry).__name__}, not an Entry")
    where = f"entry {index} ({entry.table!r}, {entry.node!r}, {entry.key!r}, {entry.child!r})"
    value = entry.value
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise TypeError(f"{where}: value must be a float, not {type(value).__name__}")
    value = float(value)
    if not math.isfinite(value):
        raise ValueError(f"{where}: value {value!r} is not finite; nothing was written")
    _check_text(entry.table, f"{where}: table", MAX_NAME_CHARS)
    _check_text(entry.node, f"{where}: node", MAX_NAME_CHARS)
    _check_text(entry.child, f"{where}: child", MAX_NAME_CHARS, empty=True)
    _check_text(entry.key, f"{where}: key", MAX_KEY_CHARS)
    try:
        json.loads(entry.key)
    except ValueError as exc:
        raise ValueError(f"{where}: key is not JSON text ({exc}); use encode_state_key()") from exc
    return entry.table, entry.node, entry.key, entry.child, value


def _game_json(robot: Any, state: Any) -> str:
    _check_text(robot, "robot id", MAX_NAME_CHARS)
    if not isinstance(state, dict):
        raise TypeError(f"the game of robot {robot!r} must be a dict, not {type(state).__name__}")
    try:
        text = json.dumps(state, separators=(",", ":"), ensure_ascii=False, allow_nan=False)
        text.encode("utf-8")  # a lone surrogate would only fail inside the transaction
    except (TypeError, ValueError) as exc:  # UnicodeEncodeError is a ValueError
        raise ValueError(f"the game of robot {robot!r} is not JSON-serialisable: {exc}") from exc
    return text


# -- the store -----------------------------------------------------------------------------------


class UserStore:
    """The per-person learned state in one SQLite file (see the module docstring).

    Every public method is thread-safe (one connection behind a lock), so Zenoh callback
    threads may call it. Use as a context manager, or call :meth:`open` and :meth:`close`.

    Args:
        path: The database file (its directory is created by :meth:`open`).
        readonly: Open for reading only: no lock, no migration, every write refused. The
            file must exist and have the current schema.
        busy_timeout_s: How long a statement waits for a lock held by another connection.
        check: Run ``PRAGMA quick_check`` on open (reads the whole file once; catches a
            damaged file at start instead of in the middle of a game).
        clock: Wall-clock source for ``created_ns`` and ``updated_ns``.
    """

    def __init__(
        self,
        path: Path | str,
        *,
        readonly: bool = False,
        busy_timeout_s: float = 5.0,
        check: bool = True,
        clock: Callable[[], int] = time.time_ns,
    ) -> None:
        self.path = Path(path)
        self.readonly = readonly
        self._busy_timeout_s = busy_timeout_s
        self._check = check
        self._clock = clock
        self._conn: sqlite3.Connection | None = None
        self._lock_fd: int | None = None
        self._mutex = threading.RLock()

    # -- lifecycle -------------------------------------------------------------------------------

    def open(self) -> UserStore:
        """Opens (creating if needed) and migrates the file; returns ``self``.

        Raises:
            StoreError: If the file is not SQLite, is damaged, is not a Brian user store, has a
                newer schema than this code, is locked by another writer, or (read-only) is
                missing or not yet migrated. The message names the file.
        """
        with self._mutex:
            if self._conn is not None:
                return self
            try:
                if self.readonly:
                    if not self.path.is_file():
                        raise StoreError(f"{self.path}: no such user store (opened read-only)")
                else:
                    created = [d for d in (self.path.parent, *self.path.parent.parents) if not d.exists()]
                    self.path.parent.mkdir(parents=True, exist_ok=True)
                    self._take_writer_lock()
                self._check_not_truncated()
                self._conn = self._connect()
                version = self._identify()
                if self._check:  # before anything is written: a damaged file is left as it was
                    self._quick_check()
                if not self.readonly:
                    self._check_writable(version)
                self._configure()
                for step in range(version, SCHEMA_VERSION):
                    self._migrate_step(step)
                if not self.readonly:
                    # SQLite fsyncs the directory when it creates a WAL file but not when it
                    # creates the database file itself: without this, a power cut soon after
                    # the first updates could lose the new file's directory entry.
                    for directory in {self.path.parent, *(d.parent for d in created)}:
                        _fsync_directory(directory)
            except OSError as exc:
                self._close_quietly()
                raise StoreError(f"{self.path}: cannot open: {exc}") from exc
            except BaseException:
                self._close_quietly()
                raise
            return self

    def close(self) -> None:
        """Closes the file (checkpointing the WAL) and releases the writer lock. Idempotent."""
        with self._mutex:
            conn, self._conn = self._conn, None
            try:
                if conn is not None:
                    conn.close()
            except sqlite3.Error as exc:
                raise StoreError(f"{self.path}: closing failed: {exc}") from exc
            finally:
                self._release_writer_lock()

    def __enter__(self) -> UserStore:
        return self.open()

    def __exit__(self, *exc_info: object) -> None:
        self.close()

    @property
    def is_open(self) -> bool:
        """Whether the store is open."""
        return self._conn is not None

    def _close_quietly(self) -> None:
        conn, self._conn = self._conn, None
        if conn is not None:
            try:
                conn.close()
            except sqlite3.Error:
                pass
        self._release_writer_lock()

    @property
    def _lock_path(self) -> Path:
        # Named after the file itself, however it is reached: a symlink to the same database
        # must meet the same lock.
        real = self.path.resolve()
        return real.with_name(real.name + ".lock")

    def _take_writer_lock(self) -> None:
        if fcntl is None:  # pragma: no cover
            return
        # A sidecar file, not the database: SQLite's own POSIX locks on the database must not
        # interact with ours (on some file systems flock is emulated with POSIX locks).
        fd = os.open(self._lock_path, os.O_RDWR | os.O_CREAT, 0o644)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            try:
                holder = os.read(fd, 64).decode("ascii", "replace").strip() or "unknown"
            finally:
                os.close(fd)
            raise StoreError(
                f"{self.path}: locked by another writer (pid {holder}); only one deliberation "
                "service may write a user store; open it with readonly=True to read"
            ) from None
        os.ftruncate(fd, 0)
        os.write(fd, f"{os.getpid()}\n".encode("ascii"))
        self._lock_fd = fd

    def _release_writer_lock(self) -> None:
        fd, self._lock_fd = self._lock_fd, None
        if fd is not None:
            os.close(fd)  # closing the descriptor releases the flock

    def _check_not_truncated(self) -> None:
        """Refuses a cleanly closed file shorter than its header says.

        SQLite reads missing bytes at the end of a file as zeros, so a file cut inside its last
        page opens and passes ``quick_check`` with silently damaged values.
        """
        size = _size(self.path)
        if size == 0 or _size(self.path.with_name(self.path.name + "-wal")) > 0:
            return  # new file, or pages may live in the WAL: recovery and quick_check decide
        with open(self.path, "rb") as handle:
            header = handle.read(100)
        if len(header) < 100 or not header.startswith(b"SQLite format 3\x00"):
            return  # SQLite itself reports "not a database"
        page_size = int.from_bytes(header[16:18], "big")
        page_size = 65536 if page_size == 1 else page_size
        pages = int.from_bytes(header[28:32], "big")
        # The header's page count is only trusted when written with the current change counter.
        trusted = header[92:96] == header[24:28] and pages > 0
        if page_size < 512 or page_size & (page_size - 1):
            return  # not a valid header: SQLite itself reports the file as damaged
        if size % page_size or (trusted and size < pages * page_size):
            expected = f"{pages} pages of {page_size} bytes" if trusted else f"whole pages of {page_size} bytes"
            raise StoreError(f"{self.path}: the database is truncated: {size} bytes, but its header records {expected}")

    def _connect(self) -> sqlite3.Connection:
        try:
            if self.readonly:
                target = f"{self.path.resolve().as_uri()}?mode=ro"
                conn = sqlite3.connect(
                    target, uri=True, timeout=self._busy_timeout_s, isolation_level=None, check_same_thread=False
                )
            else:
                conn = sqlite3.connect(
                    self.path, timeout=self._busy_timeout_s, isolation_level=None, check_same_thread=False
                )
        except sqlite3.Error as exc:
            raise StoreError(f"{self.path}: cannot open: {exc}") from exc
        return conn

    def _identify(self) -> int:
        """Checks that the file is a Brian user store this code can use; returns its version."""
        conn = self._db
        try:
            # The first read of the header: a file that is not SQLite fails here. Nothing is
            # written before this check passes, so a foreign file is left as it was.
            version = conn.execute("PRAGMA user_version").fetchone()[0]
            app_id = conn.execute("PRAGMA application_id").fetchone()[0]
            tables = [r[0] for r in conn.execute("SELECT name FROM sqlite_master WHERE type = 'table'")]
        except sqlite3.DatabaseError as exc:
            raise self._failure("open", exc) from exc
        # A new file is empty with neither mark; every Brian store of version 1 or more has our
        # application id (the first migration step sets it in the same transaction).
        if (app_id != APPLICATION_ID and (app_id != 0 or version > 0)) or (version == 0 and tables):
            raise StoreError(
                f"{self.path}: an SQLite file but not a Brian user store "
                f"(application_id {app_id:#x}, user_version {version}, tables {tables[:5]})"
            )
        if version > SCHEMA_VERSION:
            raise StoreError(
                f"{self.path}: schema version {version} is newer than this code understands "
                f"(up to {SCHEMA_VERSION}); it was written by a newer Brian: upgrade, do not downgrade"
            )
        if version < SCHEMA_VERSION and self.readonly:
            raise StoreError(
                f"{self.path}: schema version {version} is older than this code's {SCHEMA_VERSION}; "
                "open it read-write once (start the deliberation service) to migrate it"
            )
        return version

    def _configure(self) -> None:
        conn = self._db
        try:
            if self.readonly:
                conn.execute("PRAGMA query_only = ON")
            else:
                mode = conn.execute("PRAGMA journal_mode = WAL").fetchone()[0]
                if str(mode).lower() != "wal":
                    raise StoreError(f"{self.path}: cannot switch to WAL mode (journal_mode is {mode!r})")
                conn.execute("PRAGMA synchronous = FULL")
                conn.execute("PRAGMA fullfsync = ON")
                conn.execute("PRAGMA checkpoint_fullfsync = ON")
                # Without a limit, the WAL file keeps its largest size forever after a burst.
                conn.execute("PRAGMA journal_size_limit = 4194304")
            conn.execute("PRAGMA foreign_keys = ON")
        except sqlite3.DatabaseError as exc:
            raise self._failure("open", exc) from exc

    def _failure(self, what: str, exc: BaseException) -> StoreError:
        name = getattr(exc, "sqlite_errorname", "") or ""
        causes = {
            "SQLITE_BUSY": "the file is locked by another process",
            "SQLITE_LOCKED": "the file is locked by another connection",
            "SQLITE_NOTADB": "not an SQLite database (corrupt, or some other file)",
            "SQLITE_CORRUPT": "the database is damaged",
            "SQLITE_READONLY": "the file or its directory is not writable",
            "SQLITE_FULL": "the disk is full",
            "SQLITE_IOERR": "an I/O error (failing or removed storage?)",
            "SQLITE_CANTOPEN": "the file cannot be opened",
        }
        cause = next((text for code, text in causes.items() if name.startswith(code)), None)
        detail = f"{exc} [{name}]" if name else str(exc)
        return StoreError(f"{self.path}: {what} failed: {f'{cause} ({detail})' if cause else detail}")

    def _migrate_step(self, step: int) -> None:
        conn = self._db
        try:
            conn.execute("BEGIN IMMEDIATE")
            try:
                # Re-read inside the write lock: another writer may have migrated meanwhile.
                if conn.execute("PRAGMA user_version").fetchone()[0] != step:
                    conn.execute("ROLLBACK")
                    return
                for statement in MIGRATIONS[step]:
                    conn.execute(statement)
                conn.execute(f"PRAGMA user_version = {step + 1}")
                conn.execute("COMMIT")
            except BaseException:
                if conn.in_transaction:
                    conn.execute("ROLLBACK")
                raise
        except sqlite3.DatabaseError as exc:
            raise self._failure(f"migration from schema version {step} to {step + 1}", exc) from exc

    def _check_writable(self, version: int) -> None:
        """Refuses a file SQLite can only read (no write permission, a read-only file system): it
        opens such a file read-only without a word, and the first update of a game would fail.
        The probe rewrites the schema version it has, in a transaction that is rolled back."""
        conn = self._db
        try:
            conn.execute("BEGIN IMMEDIATE")
            try:
                conn.execute(f"PRAGMA user_version = {int(version)}")
            finally:
                conn.execute("ROLLBACK")
        except sqlite3.DatabaseError as exc:
            raise self._failure("open for writing", exc) from exc

    def _quick_check(self) -> None:
        try:
            rows = [r[0] for r in self._db.execute("PRAGMA quick_check(5)")]
        except sqlite3.DatabaseError as exc:
            raise self._failure("integrity check", exc) from exc
        if rows != ["ok"]:
            raise StoreError(f"{self.path}: the database is damaged (quick_check: {'; '.join(rows)})")

    # -- helpers ---------------------------------------------------------------------------------

    @property
    def _db(self) -> sqlite3.Connection:
        if self._conn is None:
            raise StoreError(f"{self.path}: the store is not open (call open() or use it as a context manager)")
        return self._conn

    @contextmanager
    def _reading(self, what: str) -> Iterator[sqlite3.Connection]:
        with self._mutex:
            conn = self._db
            try:
                yield conn
            except sqlite3.DatabaseError as exc:
                raise self._failure(what, exc) from exc

    @contextmanager
    def _writing(self, what: str) -> Iterator[sqlite3.Connection]:
        """One write transaction: ``BEGIN IMMEDIATE`` ... ``COMMIT`` (rolled back on any error)."""
        with self._mutex:
            if self.readonly:
                raise StoreError(f"{self.path}: opened read-only; cannot {what}")
            conn = self._db
            try:
                # IMMEDIATE takes the write lock now, so a busy file fails before any work.
                conn.execute("BEGIN IMMEDIATE")
                try:
                    yield conn
                    conn.execute("COMMIT")
                except BaseException:
                    if conn.in_transaction:
                        conn.execute("ROLLBACK")
                    raise
            except sqlite3.DatabaseError as exc:
                raise self._failure(f"{what} (nothing was written)", exc) from exc

    @staticmethod
    def _uid(conn: sqlite3.Connection, user_id: str) -> int | None:
        row = conn.execute("SELECT uid FROM users WHERE user_id = ?", (user_id,)).fetchone()
        return None if row is None else row[0]

    # -- writing ---------------------------------------------------------------------------------

    def commit_update(
        self,
        user_id: str,
        entries: Iterable[Entry],
        counters: dict[str, int] | None = None,
        *,
        graph_hash: str | None = None,
        game: tuple[str, dict[str, Any] | None] | None = None,
    ) -> int:
        """Commits one update of a person in one transaction; returns the person's new ``seq``.

        Upserts ``entries`` (a later entry with the same key wins, also within one call), adds
        ``counters`` to the stored ones, bumps ``seq`` by one (a new person gets ``seq`` 1),
        records ``graph_hash`` if given, and writes or clears the active game of a robot.
        Returns only after ``COMMIT`` (WAL fsynced), so an update acknowledged after this call
        survives a crash of the process or a power cut. Everything is validated before the
        transaction starts: on any error nothing is written.

        Args:
            user_id: The person (1 to 64 characters).
            entries: Values to insert or overwrite; may be empty (then only counters and seq).
            counters: Increments, added to the stored counters (absent counters start at 0).
            graph_hash: Hash of the task graph the values belong to; ``None`` keeps the stored one.
            game: ``(robot, state)`` to record ``state`` (a JSON-able dict) as the robot's
                active game with this person, or ``(robot, None)`` to clear it in the same
                transaction (the last update of a game and its end are then one commit).

        Returns:
            The person's ``seq`` after this update.

        Raises:
            ValueError: A value is NaN or infinite, an id is empty or too long, a key is not
                JSON, a game is not JSON-serialisable, ...
            TypeError: An argument has the wrong type.
            StoreError: The file could not be written (locked, damaged, read-only, not open).
        """
        check_user_id(user_id)
        rows = [_entry_row(entry, i) for i, entry in enumerate(entries)]
        increments = [
            (_check_text(name, "counter name", MAX_NAME_CHARS), _check_int(value, f"counter {name!r}"))
            for name, value in (counters or {}).items()
        ]
        if graph_hash is not None:
            _check_text(graph_hash, "graph hash", MAX_NAME_CHARS)
        game_robot, game_json = None, None
        if game is not None:
            game_robot, state = game
            if state is None:
                _check_text(game_robot, "robot id", MAX_NAME_CHARS)
            else:
                game_json = _game_json(game_robot, state)
        now = self._clock()
        with self._writing(f"commit an update of user {user_id!r}") as conn:
            uid, seq = conn.execute(
                """INSERT INTO users (user_id, seq, created_ns, updated_ns, graph_hash)
                   VALUES (?, 1, ?, ?, ?)
                   ON CONFLICT (user_id) DO UPDATE SET
                       seq = seq + 1,
                       updated_ns = excluded.updated_ns,
                       graph_hash = coalesce(excluded.graph_hash, graph_hash)
                   RETURNING uid, seq""",
                (user_id, now, now, graph_hash),
            ).fetchall()[0]
            if rows:
                conn.executemany(
                    """INSERT INTO entries (uid, tbl, node, key, child, value) VALUES (?, ?, ?, ?, ?, ?)
                       ON CONFLICT (uid, tbl, node, key, child) DO UPDATE SET value = excluded.value""",
                    [(uid, *row) for row in rows],
                )
            if increments:
                conn.executemany(
                    """INSERT INTO counters (uid, name, value) VALUES (?, ?, ?)
                       ON CONFLICT (uid, name) DO UPDATE SET value = value + excluded.value""",
                    [(uid, name, value) for name, value in increments],
                )
            if game_robot is not None:
                if game_json is None:
                    conn.execute("DELETE FROM active_games WHERE robot = ?", (game_robot,))
                else:
                    conn.execute(
                        """INSERT INTO active_games (robot, uid, state, updated_ns) VALUES (?, ?, ?, ?)
                           ON CONFLICT (robot) DO UPDATE SET
                               uid = excluded.uid, state = excluded.state, updated_ns = excluded.updated_ns""",
                        (game_robot, uid, game_json, now),
                    )
        return seq

    def reset(self, user_id: str, *, keep_counters: Iterable[str] = ()) -> bool:
        """Forgets a person's learned values but keeps the person.

        Deleted: every entry, every counter (except those named in ``keep_counters``) and the
        graph hash. Kept: the user id, ``created_ns`` and the person's active games (a game in
        progress goes on with the stage-1 policy). ``seq`` is bumped by one, not reset: it only
        ever grows, so "stored seq >= acknowledged seq" holds across a reset.

        Args:
            user_id: The person.
            keep_counters: Counter names to keep (e.g. ``{"games"}``).

        Returns:
            Whether the person existed.
        """
        check_user_id(user_id)
        keep = sorted({_check_text(name, "counter name", MAX_NAME_CHARS) for name in keep_counters})
        with self._writing(f"reset user {user_id!r}") as conn:
            uid = self._uid(conn, user_id)
            if uid is None:
                return False
            conn.execute("DELETE FROM entries WHERE uid = ?", (uid,))
            marks = ",".join("?" * len(keep))
            conn.execute(f"DELETE FROM counters WHERE uid = ? AND name NOT IN ({marks})", (uid, *keep))
            conn.execute(
                "UPDATE users SET seq = seq + 1, updated_ns = ?, graph_hash = NULL WHERE uid = ?",
                (self._clock(), uid),
            )
        return True

    def delete(self, user_id: str) -> bool:
        """Forgets a person entirely: the user row, entries, counters and their active games.

        Returns:
            Whether the person existed.
        """
        check_user_id(user_id)
        with self._writing(f"delete user {user_id!r}") as conn:
            # ON DELETE CASCADE removes entries, counters and active_games rows.
            return conn.execute("DELETE FROM users WHERE user_id = ?", (user_id,)).rowcount > 0

    def clear_game(self, robot: str) -> None:
        """Forgets the active game of ``robot`` (no error if there is none)."""
        _check_text(robot, "robot id", MAX_NAME_CHARS)
        with self._writing(f"clear the game of robot {robot!r}") as conn:
            conn.execute("DELETE FROM active_games WHERE robot = ?", (robot,))

    # -- reading ---------------------------------------------------------------------------------

    def load(self, user_id: str) -> UserRecord | None:
        """Returns everything stored about a person, or ``None`` if unknown."""
        check_user_id(user_id)
        with self._reading(f"load user {user_id!r}") as conn:
            # One read transaction, so the three queries see the same commit.
            conn.execute("BEGIN")
            try:
                row = conn.execute(
                    "SELECT uid, seq, created_ns, updated_ns, graph_hash FROM users WHERE user_id = ?", (user_id,)
                ).fetchone()
                if row is None:
                    return None
                uid, seq, created_ns, updated_ns, graph_hash = row
                counters = dict(conn.execute("SELECT name, value FROM counters WHERE uid = ?", (uid,)))
                entries = [
                    Entry(*r)
                    for r in conn.execute(
                        "SELECT tbl, node, key, child, value FROM entries WHERE uid = ? ORDER BY tbl, node, key, child",
                        (uid,),
                    )
                ]
            finally:
                conn.execute("COMMIT")
        return UserRecord(user_id, seq, created_ns, updated_ns, counters, entries, graph_hash)

    def list_users(self) -> list[dict[str, Any]]:
        """Lists every person, cheaply (no entries read).

        Returns:
            One dict per person, ordered by id: ``user_id``, ``seq``, ``games`` (the robots
            with an active game with this person), ``created_ns``, ``updated_ns``.
        """
        with self._reading("list users") as conn:
            conn.execute("BEGIN")
            try:
                games: dict[int, list[str]] = {}
                for robot, uid in conn.execute("SELECT robot, uid FROM active_games ORDER BY robot"):
                    games.setdefault(uid, []).append(robot)
                users = conn.execute(
                    "SELECT uid, user_id, seq, created_ns, updated_ns FROM users ORDER BY user_id"
                ).fetchall()
            finally:
                conn.execute("COMMIT")
        return [
            {"user_id": user_id, "seq": seq, "games": games.get(uid, []), "created_ns": created, "updated_ns": updated}
            for uid, user_id, seq, created, updated in users
        ]

    def export(self, user_id: str) -> dict[str, Any]:
        """Returns everything stored about a person as a JSON-serialisable dict.

        Keys: ``format``, ``schema_version``, ``user_id``, ``seq``, ``created_ns``,
        ``updated_ns``, ``graph_hash``, ``counters``, ``entries`` (a list of dicts with
        ``table``, ``node``, ``key``, ``child``, ``value``) and ``active_games``
        (robot -> game state, the games this person is playing; a game that cannot be read
        is ``{"unreadable": why}``).

        Raises:
            KeyError: If the person is unknown.
        """
        with self._mutex:
            record = self.load(user_id)
            if record is None:
                raise KeyError(f"no user {user_id!r} in {self.path}")
            with self._reading(f"export user {user_id!r}") as conn:
                games = {
                    robot: self._exported_game(robot, state)
                    for robot, state in conn.execute(
                        """SELECT g.robot, g.state FROM active_games g JOIN users u ON u.uid = g.uid
                           WHERE u.user_id = ? ORDER BY g.robot""",
                        (user_id,),
                    )
                }
        return {
            "format": EXPORT_FORMAT,
            "schema_version": SCHEMA_VERSION,
            "user_id": record.user_id,
            "seq": record.seq,
            "created_ns": record.created_ns,
            "updated_ns": record.updated_ns,
            "graph_hash": record.graph_hash,
            "counters": dict(sorted(record.counters.items())),
            "entries": [
                {"table": e.table, "node": e.node, "key": e.key, "child": e.child, "value": e.value}
                for e in record.entries
            ],
            "active_games": games,
        }

    def active_game(self, robot: str) -> dict[str, Any] | None:
        """Returns the active game of ``robot`` as committed, or ``None``."""
        _check_text(robot, "robot id", MAX_NAME_CHARS)
        with self._reading(f"read the game of robot {robot!r}") as conn:
            row = conn.execute("SELECT state FROM active_games WHERE robot = ?", (robot,)).fetchone()
        return None if row is None else self._game_state(robot, row[0])

    def active_game_user(self, robot: str) -> str | None:
        """Returns the person ``robot``'s active game is with, or ``None`` if it has no game."""
        _check_text(robot, "robot id", MAX_NAME_CHARS)
        with self._reading(f"read the game of robot {robot!r}") as conn:
            row = conn.execute(
                "SELECT u.user_id FROM active_games g JOIN users u ON u.uid = g.uid WHERE g.robot = ?", (robot,)
            ).fetchone()
        return None if row is None else row[0]

    def active_games(self) -> dict[str, dict[str, Any]]:
        """Returns every robot's active game: robot -> game state."""
        with self._reading("read the active games") as conn:
            rows = conn.execute("SELECT robot, state FROM active_games ORDER BY robot").fetchall()
        return {robot: self._game_state(robot, state) for robot, state in rows}

    def _exported_game(self, robot: str, text: Any) -> dict[str, Any]:
        """A stored game for an export; one that cannot be read is marked, not fatal to the export."""
        try:
            return self._game_state(robot, text)
        except StoreError as exc:
            return {"unreadable": str(exc)}

    def _game_state(self, robot: str, text: Any) -> dict[str, Any]:
        """A stored game as written by :meth:`commit_update`; StoreError naming the file and robot if not."""
        try:
            state = json.loads(text)
        except (TypeError, ValueError) as exc:
            raise StoreError(f"{self.path}: the active game of robot {robot!r} is not JSON ({exc})") from None
        if not isinstance(state, dict):
            raise StoreError(f"{self.path}: the active game of robot {robot!r} is a {type(state).__name__}, "
                             "not a game")
        return state

    def stats(self) -> dict[str, Any]:
        """Returns the store's size figures.

        Keys: ``path``, ``schema_version``, ``users``, ``entries``, ``active_games``,
        ``file_bytes`` (database + WAL + shared-memory index), ``db_bytes``, ``wal_bytes``.
        ``entries`` counts every row, so this reads the entries index once.
        """
        with self._reading("read statistics") as conn:
            conn.execute("BEGIN")
            try:
                version = conn.execute("PRAGMA user_version").fetchone()[0]
                users = conn.execute("SELECT count(*) FROM users").fetchone()[0]
                entries = conn.execute("SELECT count(*) FROM entries").fetchone()[0]
                games = conn.execute("SELECT count(*) FROM active_games").fetchone()[0]
            finally:
                conn.execute("COMMIT")
        sizes = {suffix: _size(self.path.with_name(self.path.name + suffix)) for suffix in ("", "-wal", "-shm")}
        return {
            "path": str(self.path),
            "schema_version": version,
            "users": users,
            "entries": entries,
            "active_games": games,
            "file_bytes": sum(sizes.values()),
            "db_bytes": sizes[""],
            "wal_bytes": sizes["-wal"],
        }

    # -- bulk (benchmarks, tests) ----------------------------------------------------------------

    def _bulk_insert(self, records: Sequence[UserRecord]) -> None:
        """Writes many new people in one transaction (``executemany``); no per-person fsync.

        For building large stores quickly (benchmarks); the people must not exist yet.
        """
        with self._writing(f"bulk insert {len(records)} users") as conn:
            for record in records:
                check_user_id(record.user_id)
            conn.executemany(
                "INSERT INTO users (user_id, seq, created_ns, updated_ns, graph_hash) VALUES (?, ?, ?, ?, ?)",
                [(r.user_id, r.seq, r.created_ns, r.updated_ns, r.graph_hash) for r in records],
            )
            uids = dict(conn.execute("SELECT user_id, uid FROM users"))
            conn.executemany(
                "INSERT INTO entries (uid, tbl, node, key, child, value) VALUES (?, ?, ?, ?, ?, ?)",
                [
                    (uids[r.user_id], *_entry_row(e, i))
                    for r in records
                    for i, e in enumerate(r.entries)
                ],
            )
            conn.executemany(
                "INSERT INTO counters (uid, name, value) VALUES (?, ?, ?)",
                [(uids[r.user_id], name, value) for r in records for name, value in r.counters.items()],
            )


def _fsync_directory(directory: Path) -> None:
    try:
        fd = os.open(directory, os.O_RDONLY)
    except OSError:  # pragma: no cover - e.g. platforms where directories cannot be opened
        return
    try:
        os.fsync(fd)
    finally:
        os.close(fd)


def _size(path: Path) -> int:
    try:
        return path.stat().st_size
    except FileNotFoundError:
        return 0
