"""Saved tables are versioned, pickle-free, round-trip exactly and refuse the wrong graph."""

from __future__ import annotations

import gzip
import importlib.metadata
import json
from pathlib import Path

import pytest

from services.deliberation.maxq import (
    CorruptTablesError,
    FlatQAgent,
    GraphMismatchError,
    MaxQAgent,
    MaxQHParams,
    MaxQTables,
    Schedule,
    load_flat_q,
    load_maxq,
    read_metadata,
    save_agent,
)
from services.deliberation.maxq import persistence
from services.deliberation.maxq.persistence import AlgorithmMismatchError, FormatVersionError
from services.deliberation.maxq.toy_envs import FetchCorridorEnv, fetch_task_graph

LENGTH = 4
SEED = 5
HP = MaxQHParams(gamma=0.95, alpha=Schedule.inverse(0.5, 0.05, 20), max_episode_steps=40)


def trained(episodes: int = 20) -> tuple[MaxQAgent, FetchCorridorEnv]:
    env = FetchCorridorEnv(LENGTH)
    agent = MaxQAgent(fetch_task_graph(LENGTH), HP, SEED)
    for episode in range(episodes):
        agent.train_episode(env, seed=SEED if episode == 0 else None)
    return agent, env


def test_maxq_round_trip_restores_tables_settings_and_random_stream(tmp_path: Path) -> None:
    agent, env = trained()
    path = save_agent(agent, tmp_path / "maxq.json.gz")
    loaded = load_maxq(path, fetch_task_graph(LENGTH))
    assert loaded.tables == agent.tables
    assert loaded.hparams == agent.hparams and loaded.seed == SEED
    assert loaded.episodes_trained == agent.episodes_trained and loaded.visits == agent.visits
    # Training on from the file continues exactly as the original agent would.
    other_env = FetchCorridorEnv(LENGTH)
    other_env.reset(seed=99)
    env.reset(seed=99)
    for _ in range(5):
        agent.train_episode(env)
        loaded.train_episode(other_env)
    assert loaded.tables == agent.tables


def test_metadata_records_versions_hash_seed_and_algorithm(tmp_path: Path) -> None:
    agent, _ = trained(2)
    meta = read_metadata(save_agent(agent, tmp_path / "t.json.gz"))
    assert meta["format"] == "brian.maxq.tables" and meta["format_version"] == 1
    assert meta["package_version"] == persistence.package_version()
    assert meta["algorithm"] == "maxq-q" and meta["seed"] == SEED
    assert meta["graph_hash"] == agent.graph_hash()
    assert MaxQHParams.from_dict(meta["hparams"]) == HP


def test_package_version_falls_back_when_not_installed(monkeypatch: pytest.MonkeyPatch) -> None:
    def missing(name: str) -> str:
        raise importlib.metadata.PackageNotFoundError(name)

    monkeypatch.setattr(importlib.metadata, "version", missing)
    assert persistence.package_version() == "0+unknown"


def test_every_kind_of_state_key_round_trips(tmp_path: Path) -> None:
    agent = MaxQAgent(fetch_task_graph(LENGTH))
    # No 0 or 1 among the ints: Python dicts already treat them as the same key as False/True.
    keys = [7, -3, 2.5, "card", True, False, None, (), (1, (True, None)), (("a", 1), ("b", "x"))]
    agent.restore(MaxQTables(c={("Root", key, "Fetch"): float(i) for i, key in enumerate(keys)}), 0, {})
    loaded = load_maxq(save_agent(agent, tmp_path / "keys.json.gz"), fetch_task_graph(LENGTH))
    assert loaded.tables.c == agent.tables.c
    assert [type(key[1]) for key in loaded.tables.c] == [type(key) for key in keys]


def test_saving_the_same_tables_twice_gives_identical_bytes(tmp_path: Path) -> None:
    agent, _ = trained(3)
    first = save_agent(agent, tmp_path / "a.json.gz").read_bytes()
    assert save_agent(agent, tmp_path / "b.json.gz").read_bytes() == first


def test_flat_q_round_trip(tmp_path: Path) -> None:
    env = FetchCorridorEnv(LENGTH)
    flat = FlatQAgent.for_env(env, seed=SEED)
    for episode in range(10):
        flat.train_episode(env, seed=SEED if episode == 0 else None)
    label = FlatQAgent.observation_label(env)
    loaded = load_flat_q(save_agent(flat, tmp_path / "flat.json.gz"), 4, observation_id=label)
    assert loaded.q_table == flat.q_table and loaded.hparams == flat.hparams
    assert loaded.episodes_trained == flat.episodes_trained and loaded.visits == flat.visits
    with pytest.raises(GraphMismatchError):
        load_flat_q(tmp_path / "flat.json.gz", 5, observation_id=label)


def test_flat_q_tables_of_another_environment_with_as_many_actions_are_refused(tmp_path: Path) -> None:
    short, longer = FetchCorridorEnv(LENGTH), FetchCorridorEnv(LENGTH + 5)
    path = save_agent(FlatQAgent.for_env(short, seed=SEED), tmp_path / "flat.json.gz")
    with pytest.raises(GraphMismatchError):
        load_flat_q(path, 4, observation_id=FlatQAgent.observation_label(longer))


def test_a_file_for_another_graph_is_refused_naming_both_hashes(tmp_path: Path) -> None:
    agent, _ = trained(2)
    path = save_agent(agent, tmp_path / "t.json.gz")
    other = fetch_task_graph(LENGTH, abstract=False)
    with pytest.raises(GraphMismatchError) as excinfo:
        load_maxq(path, other)
    message = str(excinfo.value)
    assert agent.graph_hash() in message and other.graph_hash() in message and str(path) in message
    with pytest.raises(AlgorithmMismatchError, match="'maxq-q'"):
        load_flat_q(path, 4)


@pytest.mark.parametrize(
    "damage",
    [
        pytest.param(lambda data: data[: len(data) // 2], id="truncated"),
        pytest.param(lambda data: b"not a tables file", id="not-gzip"),
        pytest.param(lambda data: gzip.compress(b"{not json", mtime=0), id="bad-json"),
        pytest.param(lambda data: b"", id="empty"),
    ],
)
def test_a_damaged_file_gives_an_error_naming_it(tmp_path: Path, damage) -> None:
    agent, _ = trained(2)
    path = save_agent(agent, tmp_path / "t.json.gz")
    path.write_bytes(damage(path.read_bytes()))
    with pytest.raises(CorruptTablesError, match=str(path).replace("\\", "\\\\")):
        load_maxq(path, fetch_task_graph(LENGTH))


def rewrite(path: Path, change) -> None:
    document = json.loads(gzip.decompress(path.read_bytes()))
    change(document)
    path.write_bytes(gzip.compress(json.dumps(document).encode(), mtime=0))


def test_malformed_content_and_unknown_versions_are_refused(tmp_path: Path) -> None:
    agent, _ = trained(2)
    path = save_agent(agent, tmp_path / "t.json.gz")
    rewrite(path, lambda d: d["tables"]["c"].append(["Root", [], "NoSuchChild", 1.0]))
    with pytest.raises(CorruptTablesError, match="NoSuchChild"):
        load_maxq(path, fetch_task_graph(LENGTH))
    save_agent(agent, path)
    rewrite(path, lambda d: d.update(format_version=99))
    with pytest.raises(FormatVersionError, match="format_version 99"):
        load_maxq(path, fetch_task_graph(LENGTH))


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_a_value_that_is_not_finite_is_refused_when_loading_and_never_written(tmp_path: Path, bad: float) -> None:
    agent, _ = trained(2)
    path = save_agent(agent, tmp_path / "t.json.gz")
    rewrite(path, lambda d: d["tables"]["c"][0].__setitem__(3, bad))  # Python's json writes NaN
    with pytest.raises(CorruptTablesError, match=rf"{path}.*not finite"):
        load_maxq(path, fetch_task_graph(LENGTH))
    key = next(iter(agent.tables.c))
    agent.tables.c[key] = bad
    with pytest.raises(ValueError, match="not finite"):
        save_agent(agent, tmp_path / "never.json.gz")
    assert not (tmp_path / "never.json.gz").exists() and not list(tmp_path.glob(".never*"))


def test_hyper_parameters_that_are_not_finite_are_refused_when_loading(tmp_path: Path) -> None:
    agent, _ = trained(2)
    path = save_agent(agent, tmp_path / "t.json.gz")
    rewrite(path, lambda d: d["hparams"].__setitem__("initial_value", float("nan")))
    with pytest.raises(CorruptTablesError, match="initial_value must be finite"):
        load_maxq(path, fetch_task_graph(LENGTH))
