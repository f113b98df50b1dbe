"""The user store's API: round trips, upserts, seq, counters, reset/delete, export, games, checks."""

from __future__ import annotations

import json
import sqlite3
import threading
from pathlib import Path

import pytest

from services.deliberation.store import (
    APPLICATION_ID,
    EXPORT_FORMAT,
    SCHEMA_VERSION,
    Entry,
    StoreError,
    UserStore,
    decode_state_key,
    encode_state_key,
)


def v(node: str, key: tuple, value: float) -> Entry:
    return Entry("v", node, encode_state_key(key), "", value)


def c(node: str, key: tuple, child: str, value: float, table: str = "c") -> Entry:
    return Entry(table, node, encode_state_key(key), child, value)


ENTRIES = [
    c("Root", (1, 2, 0, True), "Help", 1.25),
    c("Root", (1, 2, 0, True), "Encourage", -0.5),
    c("Root", (1, 2, 0, True), "Help", 0.75, table="c_inside"),
    v("help_hint", (3, 1, 0, 1), 2.0),
]


def test_init_does_no_io_and_open_creates_the_directory_and_file(db_path: Path) -> None:
    store = UserStore(db_path)
    assert not db_path.parent.exists() and not store.is_open
    with store:
        assert db_path.is_file() and store.is_open
    assert not store.is_open


def test_open_sets_wal_full_sync_foreign_keys_and_schema(store: UserStore) -> None:
    conn = store._conn
    assert conn.execute("PRAGMA journal_mode").fetchone()[0] == "wal"
    assert conn.execute("PRAGMA synchronous").fetchone()[0] == 2  # FULL
    assert conn.execute("PRAGMA foreign_keys").fetchone()[0] == 1
    assert conn.execute("PRAGMA user_version").fetchone()[0] == SCHEMA_VERSION
    assert conn.execute("PRAGMA application_id").fetchone()[0] == APPLICATION_ID


def test_round_trip_survives_reopening(db_path: Path) -> None:
    clock = iter(range(1_000, 10_000, 10))
    with UserStore(db_path, clock=lambda: next(clock)) as store:
        assert store.commit_update("alice", ENTRIES, {"games": 1}, graph_hash="g1") == 1
        first = store.load("alice")
    with UserStore(db_path) as store:
        again = store.load("alice")
    assert again == first
    assert again.user_id == "alice" and again.seq == 1 and again.graph_hash == "g1"
    assert again.created_ns == again.updated_ns == 1_000
    assert again.counters == {"games": 1}
    assert sorted(again.entries, key=lambda e: (e.table, e.node, e.key, e.child)) == again.entries
    assert set(again.entries) == set(ENTRIES)


def test_load_of_an_unknown_person_is_none(store: UserStore) -> None:
    assert store.load("nobody") is None


def test_upserts_overwrite_and_the_last_duplicate_in_one_call_wins(store: UserStore) -> None:
    store.commit_update("alice", ENTRIES)
    changed = c("Root", (1, 2, 0, True), "Help", 9.0)
    store.commit_update("alice", [changed, v("help_hint", (3, 1, 0, 1), 5.0), v("help_hint", (3, 1, 0, 1), 6.0)])
    values = store.load("alice").values()
    assert len(values) == len(ENTRIES)
    assert values[("c", "Root", changed.key, "Help")] == 9.0
    assert values[("v", "help_hint", encode_state_key((3, 1, 0, 1)), "")] == 6.0
    assert values[("c_inside", "Root", changed.key, "Help")] == 0.75  # another table: untouched


def test_seq_increments_by_exactly_one_per_commit_and_per_person(store: UserStore) -> None:
    seqs = [store.commit_update("alice", ENTRIES[: i % 3]) for i in range(10)]
    assert seqs == list(range(1, 11))
    assert store.commit_update("bob", []) == 1
    assert store.commit_update("alice", [], {}) == 11
    assert store.load("alice").seq == 11 and store.load("bob").seq == 1


def test_counters_add_and_graph_hash_none_keeps_the_stored_one(store: UserStore) -> None:
    store.commit_update("alice", [], {"games": 1, "explorations": 2}, graph_hash="g1")
    store.commit_update("alice", [], {"games": 1, "rewards": 3})
    store.commit_update("alice", [], {"explorations": -1})
    record = store.load("alice")
    assert record.counters == {"games": 2, "explorations": 1, "rewards": 3}
    assert record.graph_hash == "g1"
    store.commit_update("alice", [], graph_hash="g2")
    assert store.load("alice").graph_hash == "g2"


def test_reset_forgets_values_and_counters_but_keeps_the_person(store: UserStore) -> None:
    store.commit_update("alice", ENTRIES, {"games": 3, "explorations": 4}, graph_hash="g1", game=("r1", {"round": 2}))
    created = store.load("alice").created_ns
    assert store.reset("alice", keep_counters={"games"}) is True
    record = store.load("alice")
    assert record.entries == [] and record.counters == {"games": 3} and record.graph_hash is None
    assert record.seq == 2 and record.created_ns == created  # seq never goes back
    assert store.active_game("r1") == {"round": 2}
    store.reset("alice")
    assert store.load("alice").counters == {}
    assert store.reset("nobody") is False


def test_delete_forgets_the_person_entirely(store: UserStore) -> None:
    store.commit_update("alice", ENTRIES, {"games": 3}, game=("r1", {"round": 2}))
    store.commit_update("bob", ENTRIES, game=("r2", {"round": 1}))
    assert store.delete("alice") is True
    assert store.load("alice") is None
    assert store.active_games() == {"r2": {"round": 1}}
    conn = store._conn
    assert conn.execute("SELECT count(*) FROM entries").fetchone()[0] == len(ENTRIES)  # bob's only
    assert conn.execute("SELECT count(*) FROM counters").fetchone()[0] == 0
    assert store.delete("alice") is False
    assert store.commit_update("alice", []) == 1  # a new person under the old id


def test_export_is_json_serialisable_and_complete(store: UserStore) -> None:
    store.commit_update("alice", ENTRIES, {"games": 1}, graph_hash="g1", game=("r1", {"round": 2, "cards": [1, 2]}))
    store.commit_update("alice", [v("help_hint", (0, 0, 0, 0), -3.5)], {"games": 1}, game=("r2", {"round": 0}))
    store.commit_update("bob", ENTRIES, game=("r3", {"round": 9}))
    exported = store.export("alice")
    assert json.loads(json.dumps(exported, allow_nan=False)) == exported
    record = store.load("alice")
    assert exported == {
        "format": EXPORT_FORMAT,
        "schema_version": SCHEMA_VERSION,
        "user_id": "alice",
        "seq": 2,
        "created_ns": record.created_ns,
        "updated_ns": record.updated_ns,
        "graph_hash": "g1",
        "counters": {"games": 2},
        "entries": [
            {"table": e.table, "node": e.node, "key": e.key, "child": e.child, "value": e.value}
            for e in record.entries
        ],
        "active_games": {"r1": {"round": 2, "cards": [1, 2]}, "r2": {"round": 0}},
    }
    assert len(exported["entries"]) == len(ENTRIES) + 1
    with pytest.raises(KeyError, match="nobody"):
        store.export("nobody")


def test_active_games_are_written_with_updates_overwritten_and_cleared(store: UserStore) -> None:
    assert store.active_game("r1") is None and store.active_games() == {}
    store.commit_update("alice", [], game=("r1", {"round": 1}))
    store.commit_update("bob", [], game=("r2", {"round": 5}))
    store.commit_update("alice", [], game=("r1", {"round": 2}))
    assert store.active_games() == {"r1": {"round": 2}, "r2": {"round": 5}}
    assert store.active_game_user("r1") == "alice" and store.active_game_user("r9") is None
    store.commit_update("carol", [], game=("r1", {"round": 0}))  # a new person on robot r1
    assert store.active_game_user("r1") == "carol"
    seq = store.load("bob").seq
    store.commit_update("bob", [v("help_hint", (0,), 1.0)], game=("r2", None))  # last update + end, one commit
    assert store.active_game("r2") is None and store.load("bob").seq == seq + 1
    store.clear_game("r1")
    store.clear_game("r1")
    assert store.active_games() == {}


def test_list_users_is_ordered_and_names_active_games(store: UserStore) -> None:
    store.commit_update("bob", ENTRIES, game=("r2", {}))
    store.commit_update("alice", [], game=("r1", {}))
    store.commit_update("alice", [], game=("r3", {}))
    listed = store.list_users()
    assert [u["user_id"] for u in listed] == ["alice", "bob"]
    assert [(u["seq"], u["games"]) for u in listed] == [(2, ["r1", "r3"]), (1, ["r2"])]
    assert set(listed[0]) == {"user_id", "seq", "games", "created_ns", "updated_ns"}


def test_stats_count_users_entries_and_bytes_including_the_wal(store: UserStore, db_path: Path) -> None:
    store.commit_update("alice", ENTRIES, game=("r1", {}))
    store.commit_update("bob", ENTRIES[:2])
    stats = store.stats()
    assert (stats["users"], stats["entries"], stats["active_games"]) == (2, len(ENTRIES) + 2, 1)
    assert stats["schema_version"] == SCHEMA_VERSION and stats["path"] == str(db_path)
    assert stats["wal_bytes"] > 0 and stats["file_bytes"] >= stats["db_bytes"] + stats["wal_bytes"]


@pytest.mark.parametrize("bad", [float("nan"), float("inf"), float("-inf")])
def test_non_finite_values_are_rejected_before_anything_is_written(store: UserStore, bad: float) -> None:
    store.commit_update("alice", ENTRIES[:1])
    with pytest.raises(ValueError, match="not finite"):
        store.commit_update("alice", [ENTRIES[1], v("help_hint", (0,), bad)], {"games": 1}, game=("r1", {}))
    record = store.load("alice")
    assert record.seq == 1 and record.entries == ENTRIES[:1] and record.counters == {}
    assert store.active_games() == {}


@pytest.mark.parametrize(
    ("user_id", "error"),
    [("", ValueError), ("x" * 65, ValueError), ("a\x00b", ValueError), ("\ud800", ValueError), (7, TypeError)],
)
def test_bad_user_ids_are_rejected(store: UserStore, user_id: object, error: type) -> None:
    with pytest.raises(error):
        store.commit_update(user_id, [])  # type: ignore[arg-type]
    assert store.list_users() == []


def test_user_ids_are_arbitrary_text_used_only_as_parameters(store: UserStore) -> None:
    ids = ["x" * 64, "Zoë 🧠", "robert'); DROP TABLE users;--", "%", "a b"]
    for user_id in ids:
        store.commit_update(user_id, ENTRIES[:1])
    assert sorted(u["user_id"] for u in store.list_users()) == sorted(ids)
    assert all(store.load(user_id).entries == ENTRIES[:1] for user_id in ids)


@pytest.mark.parametrize(
    "kwargs",
    [
        {"entries": [Entry("v", "n", "(1, 2)", "", 1.0)]},  # Python repr, not JSON
        {"entries": [Entry("v", "n", "[1]", "", True)]},  # a bool is not a value
        {"entries": [Entry("", "n", "[1]", "", 1.0)]},
        {"entries": [("v", "n", "[1]", "", 1.0)]},  # not an Entry
        {"entries": [], "counters": {"games": 1.5}},
        {"entries": [], "counters": {"games": 2**63}},
        {"entries": [], "game": ("r1", {"x": float("nan")})},
        {"entries": [], "game": ("r1", {"x": object()})},
        {"entries": [], "game": ("", {})},
    ],
)
def test_bad_entries_counters_and_games_are_rejected(store: UserStore, kwargs: dict) -> None:
    with pytest.raises((ValueError, TypeError)):
        store.commit_update("alice", **kwargs)
    assert store.load("alice") is None


def test_state_keys_round_trip_and_keep_bools_and_ints_apart() -> None:
    key = (1, 2.5, "stressed", True, None, (0, False))
    text = encode_state_key(key)
    assert text == '[1,2.5,"stressed",true,null,[0,false]]'
    assert decode_state_key(text) == key
    assert encode_state_key(True) != encode_state_key(1)
    with pytest.raises(TypeError):
        encode_state_key(({1},))


def test_commits_from_several_threads_are_serialised(store: UserStore) -> None:
    def work(name: str) -> None:
        for i in range(10):
            store.commit_update(name, [v("help_hint", (i,), float(i))], {"n": 1})

    threads = [threading.Thread(target=work, args=(f"u{t % 2}",)) for t in range(4)]
    for thread in threads:
        thread.start()
    for thread in threads:
        thread.join()
    for name in ("u0", "u1"):
        record = store.load(name)
        assert record.seq == 20 and record.counters == {"n": 20} and len(record.entries) == 10


def test_a_closed_store_refuses_to_work(db_path: Path) -> None:
    store = UserStore(db_path)
    with pytest.raises(StoreError, match="not open"):
        store.load("alice")
    store.open().close()
    store.close()
    with pytest.raises(StoreError, match=str(db_path.name)):
        store.commit_update("alice", [])


def test_a_busy_file_gives_store_error_and_writes_nothing(db_path: Path) -> None:
    with UserStore(db_path, busy_timeout_s=0.01) as store:
        store.commit_update("alice", [])
        other = sqlite3.connect(db_path, isolation_level=None)
        try:
            other.execute("BEGIN EXCLUSIVE")
            with pytest.raises(StoreError, match="locked") as caught:
                store.commit_update("alice", ENTRIES)
            assert str(db_path) in str(caught.value)
            other.execute("ROLLBACK")
        finally:
            other.close()
        assert store.load("alice").seq == 1 and store.load("alice").entries == []


@pytest.mark.parametrize(("text", "what"), [("{not json", "not JSON"), ("[1, 2]", "a list, not a game")])
def test_an_active_game_that_is_not_a_saved_game_is_an_error_naming_the_file_and_robot(store, db_path, text,
                                                                                         what) -> None:
    store.commit_update("anna", [], {}, game=("r1", {"round": 1}))
    conn = sqlite3.connect(db_path)  # edited by hand, or a partly restored backup
    conn.execute("UPDATE active_games SET state = ?", (text,))
    conn.commit()
    conn.close()
    for read in (lambda: store.active_game("r1"), store.active_games):
        with pytest.raises(StoreError, match=rf"{db_path}.*robot 'r1' is {what}"):
            read()
