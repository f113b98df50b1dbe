"""Versioned, pickle-free files for learned MAXQ and flat-Q tables.

A file is gzip-compressed UTF-8 JSON (gzip ``mtime`` 0, so the same tables give the same
bytes) holding one object::

    {
      "format": "brian.maxq.tables",  "format_version": 1,
      "package_version": "0.1.0",     # brian-hri, or "0+unknown" when not installed
      "algorithm": "maxq-q" | "flat-q",
      "graph_hash": "<sha256>",        # TaskGraph.graph_hash() / FlatQAgent.graph_hash()
      "graph": {...},                  # the hashed structure, for people reading the file
      "seed": 0, "hparams": {...},
      "progress": {"episodes_trained": 0, "visits": {...}},
      "rng_state": {...},              # numpy bit-generator state: training resumes exactly
      "tables": {"v": [[primitive, key, value], ...],
                 "c": [[task, key, child, value], ...],
                 "c_inside": [[task, key, child, value], ...]}   # maxq-q
             or {"q": [[key, action, value], ...]}               # flat-q
    }

State keys are canonical (see :func:`~.states.canonical_state`): ints, floats, strs, bools,
``None`` and tuples, written as the JSON scalars and arrays they map to. JSON arrays are read
back as tuples, so every key round-trips exactly (JSON keeps ``true`` and ``1`` apart).

Loading checks the format name and version, the algorithm, and the graph hash. A file
learned for another task graph is refused with both hashes named, and a damaged file is
refused with its path named.
"""

from __future__ import annotations

import gzip
import importlib.metadata
import json
import math
import os
import tempfile
import zlib
from collections.abc import Callable, Hashable
from pathlib import Path
from typing import Any

from services.deliberation.maxq.flat_q import ALGORITHM as FLAT_Q_ALGORITHM
from services.deliberation.maxq.flat_q import FlatQAgent, FlatQHParams
from services.deliberation.maxq.graph import IDENTITY_ABSTRACTION_ID, TaskGraph
from services.deliberation.maxq.maxq import ALGORITHM as MAXQ_ALGORITHM
from services.deliberation.maxq.maxq import MaxQAgent, MaxQHParams, MaxQTables
from services.deliberation.maxq.states import StateKey, canonical_state

__all__ = [
    "FORMAT_NAME",
    "FORMAT_VERSION",
    "PACKAGE_NAME",
    "UNKNOWN_PACKAGE_VERSION",
    "AlgorithmMismatchError",
    "CorruptTablesError",
    "FormatVersionError",
    "GraphMismatchError",
    "PersistenceError",
    "load_flat_q",
    "load_maxq",
    "package_version",
    "read_metadata",
    "save_agent",
]

FORMAT_NAME = "brian.maxq.tables"
"""The ``format`` field of every file."""

FORMAT_VERSION = 1
"""Current file-format version; bumped on any incompatible change."""

PACKAGE_NAME = "brian-hri"
"""Distribution whose version is recorded in saved files."""

UNKNOWN_PACKAGE_VERSION = "0+unknown"
"""Recorded when the package is not installed (e.g. running from a source checkout)."""


class PersistenceError(Exception):
    """Base class of errors raised when reading saved tables."""


class CorruptTablesError(PersistenceError):
    """The file is not a readable tables file (truncated, not gzip, bad JSON or structure)."""


class FormatVersionError(PersistenceError):
    """The file uses a format name or version this code cannot read."""


class GraphMismatchError(PersistenceError):
    """The file was learned for a different task graph (or flat-learner spec)."""


class AlgorithmMismatchError(PersistenceError):
    """The file holds tables of another algorithm than the one asked for."""


def package_version() -> str:
    """Returns the installed ``brian-hri`` version, or ``"0+unknown"`` if not installed."""
    try:
        return importlib.metadata.version(PACKAGE_NAME)
    except importlib.metadata.PackageNotFoundError:
        return UNKNOWN_PACKAGE_VERSION


# -- keys ---------------------------------------------------------------------------------------


def _encode_key(key: StateKey) -> Any:
    if isinstance(key, tuple):
        return [_encode_key(item) for item in key]
    return key


def _decode_key(raw: Any) -> StateKey:
    if isinstance(raw, list):
        return tuple(_decode_key(item) for item in raw)
    if raw is None or isinstance(raw, (bool, int, float, str)):
        return raw
    raise ValueError(f"invalid state key element {raw!r}")


def encode_key(key: StateKey) -> Any:
    """A state key as JSON-ready data (tuples become lists); the inverse of :func:`decode_key`."""
    return _encode_key(key)


def decode_key(raw: Any) -> StateKey:
    """A state key from its JSON form (lists become tuples)."""
    return _decode_key(raw)


# -- writing -------------------------------------------------------------------------------------


def _tables_payload(agent: MaxQAgent | FlatQAgent) -> tuple[str, dict[str, Any], dict[str, Any]]:
    if isinstance(agent, MaxQAgent):
        tables = agent.tables
        payload = {
            "v": [[name, _encode_key(key), value] for (name, key), value in tables.v.items()],
            "c": [[task, _encode_key(key), child, value] for (task, key, child), value in tables.c.items()],
            "c_inside": [
                [task, _encode_key(key), child, value]
                for (task, key, child), value in tables.c_inside.items()
            ],
        }
        return MAXQ_ALGORITHM, agent.graph.describe(), payload
    if isinstance(agent, FlatQAgent):
        payload = {"q": [[_encode_key(key), action, value] for (key, action), value in agent.q_table.items()]}
        return FLAT_Q_ALGORITHM, agent.describe(), payload
    raise TypeError(f"cannot save a {type(agent).__name__}; expected MaxQAgent or FlatQAgent")


def save_agent(agent: MaxQAgent | FlatQAgent, path: str | os.PathLike[str]) -> Path:
    """Writes an agent's tables and metadata to ``path`` (atomically: temp file + rename).

    Args:
        agent: A :class:`MaxQAgent` or :class:`FlatQAgent`.
        path: Destination file (conventionally ``*.json.gz``).

    Returns:
        The path written.
    """
    algorithm, graph, tables = _tables_payload(agent)
    document = {
        "format": FORMAT_NAME,
        "format_version": FORMAT_VERSION,
        "package_version": package_version(),
        "algorithm": algorithm,
        "graph_hash": agent.graph_hash(),
        "graph": graph,
        "seed": agent.seed,
        "hparams": agent.hparams.to_dict(),
        "progress": {"episodes_trained": agent.episodes_trained, "visits": agent.visits},
        "rng_state": agent.rng.bit_generator.state,
        "tables": tables,
    }
    try:  # a NaN or infinite value is a learning bug: refuse to keep it rather than load it later
        text = json.dumps(document, separators=(",", ":"), allow_nan=False)
    except ValueError as exc:
        raise ValueError(f"{path}: the agent holds a value that is not finite ({exc}); nothing written") from None
    data = gzip.compress(text.encode("utf-8"), mtime=0)
    target = Path(path)
    target.parent.mkdir(parents=True, exist_ok=True)
    handle = tempfile.NamedTemporaryFile(dir=target.parent, prefix=f".{target.name}.", delete=False)
    try:
        with handle:
            handle.write(data)
            handle.flush()
            os.fsync(handle.fileno())
        os.replace(handle.name, target)
    except BaseException:
        Path(handle.name).unlink(missing_ok=True)
        raise
    return target


# -- reading -------------------------------------------------------------------------------------


def _read_document(path: Path) -> dict[str, Any]:
    raw = path.read_bytes()
    try:
        document = json.loads(gzip.decompress(raw).decode("utf-8"))
    except (OSError, EOFError, zlib.error, UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise CorruptTablesError(f"{path}: not a readable tables file ({type(exc).__name__}: {exc})") from exc
    if not isinstance(document, dict):
        raise CorruptTablesError(f"{path}: expected a JSON object at the top level")
    if document.get("format") != FORMAT_NAME:
        raise FormatVersionError(f"{path}: format is {document.get('format')!r}, expected {FORMAT_NAME!r}")
    version = document.get("format_version")
    if version != FORMAT_VERSION:
        raise FormatVersionError(
            f"{path}: format_version {version!r} is not supported (this code reads {FORMAT_VERSION})"
        )
    return document


def read_metadata(path: str | os.PathLike[str]) -> dict[str, Any]:
    """Returns a file's metadata (everything except the tables).

    Args:
        path: A file written by :func:`save_agent`.

    Raises:
        CorruptTablesError: If the file is damaged.
        FormatVersionError: If the format name or version is not supported.
    """
    document = _read_document(Path(path))
    return {k: v for k, v in document.items() if k != "tables"}


def _check_algorithm(document: dict[str, Any], path: Path, algorithm: str) -> None:
    if document.get("algorithm") != algorithm:
        raise AlgorithmMismatchError(f"{path}: holds {document.get('algorithm')!r} tables, not {algorithm!r}")


def _check_hash(document: dict[str, Any], path: Path, expected_hash: str) -> None:
    found = document.get("graph_hash")
    if found != expected_hash:
        raise GraphMismatchError(
            f"{path}: tables were learned for task graph {found}, but the graph given has hash "
            f"{expected_hash}; the graph's structure or abstraction_ids changed since they were saved"
        )


def _float(value: Any) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ValueError(f"table value {value!r} is not a number")
    if not math.isfinite(value):
        raise ValueError(f"table value {value!r} is not finite")
    return float(value)


def _name(value: Any, known: Any) -> str:
    if not isinstance(value, str) or value not in known:
        raise ValueError(f"unknown node name {value!r} in table")
    return value


def _structured(path: Path, build: Callable[[], Any]) -> Any:
    try:
        return build()
    except (KeyError, IndexError, TypeError, ValueError) as exc:
        raise CorruptTablesError(f"{path}: malformed content ({type(exc).__name__}: {exc})") from exc


def load_maxq(path: str | os.PathLike[str], graph: TaskGraph) -> MaxQAgent:
    """Reads a :class:`MaxQAgent` saved by :func:`save_agent`.

    The agent is rebuilt with the file's hyper-parameters and seed, and its counters and
    random stream are restored, so training can resume where it stopped.

    Args:
        path: A file written by :func:`save_agent`.
        graph: The task graph; its hash must equal the one recorded in the file.

    Raises:
        CorruptTablesError: If the file is damaged (names the file).
        FormatVersionError: If the format name or version is not supported.
        AlgorithmMismatchError: If the file holds flat-Q tables.
        GraphMismatchError: If the graph's hash differs from the file's (names both).
    """
    where = Path(path)
    document = _read_document(where)
    _check_algorithm(document, where, MAXQ_ALGORITHM)
    _check_hash(document, where, graph.graph_hash())

    def build() -> MaxQAgent:
        primitives, tasks = graph.primitives, graph.tasks
        raw = document["tables"]

        def completion(rows: list[Any]) -> dict[tuple[str, StateKey, str], float]:
            out = {}
            for task, key, child, value in rows:
                name = _name(task, tasks)
                out[(name, _decode_key(key), _name(child, tasks[name].children))] = _float(value)
            return out

        tables = MaxQTables(
            v={(_name(n, primitives), _decode_key(k)): _float(v) for n, k, v in raw["v"]},
            c=completion(raw["c"]),
            c_inside=completion(raw["c_inside"]),
        )
        agent = MaxQAgent(graph, MaxQHParams.from_dict(document["hparams"]), int(document["seed"]))
        progress = document["progress"]
        episodes, visits = int(progress["episodes_trained"]), dict(progress["visits"])
        agent.restore(tables, episodes, visits, document.get("rng_state"))
        return agent

    return _structured(where, build)


def load_flat_q(
    path: str | os.PathLike[str],
    n_actions: int,
    *,
    action_start: int = 0,
    state_key: Callable[[Any], Hashable] = canonical_state,
    state_key_id: str = IDENTITY_ABSTRACTION_ID,
    observation_id: str = "",
) -> FlatQAgent:
    """Reads a :class:`FlatQAgent` saved by :func:`save_agent`.

    Args:
        path: A file written by :func:`save_agent`.
        n_actions: The action-space size the agent was built for.
        action_start: The action space's ``start``.
        state_key: The agent's state-key function.
        state_key_id: Its version label; together with the actions it must match the file.
        observation_id: The environment's :meth:`FlatQAgent.observation_label` (an agent made
            with :meth:`FlatQAgent.for_env` records it); it must match the file's too.

    Raises:
        CorruptTablesError: If the file is damaged (names the file).
        FormatVersionError: If the format name or version is not supported.
        AlgorithmMismatchError: If the file holds MAXQ tables.
        GraphMismatchError: If the actions, state-key or observation label differ from the file's.
    """
    where = Path(path)
    document = _read_document(where)
    _check_algorithm(document, where, FLAT_Q_ALGORITHM)

    def build_empty() -> FlatQAgent:
        return FlatQAgent(
            n_actions,
            FlatQHParams.from_dict(document["hparams"]),
            int(document["seed"]),
            action_start=action_start,
            state_key=state_key,
            state_key_id=state_key_id,
            observation_id=observation_id,
        )

    agent = _structured(where, build_empty)
    _check_hash(document, where, agent.graph_hash())

    def build() -> FlatQAgent:
        actions = set(agent.actions)
        table: dict[tuple[StateKey, int], float] = {}
        for k, a, v in document["tables"]["q"]:
            if isinstance(a, bool) or not isinstance(a, int) or a not in actions:
                raise ValueError(f"action {a!r} is not one of {sorted(actions)}")
            table[(_decode_key(k), a)] = _float(v)
        progress = document["progress"]
        episodes, visits = int(progress["episodes_trained"]), dict(progress["visits"])
        agent.restore(table, episodes, visits, document.get("rng_state"))
        return agent

    return _structured(where, build)
