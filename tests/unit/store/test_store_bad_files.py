"""Files the store must refuse, with a StoreError naming the file: never silently start empty."""

from __future__ import annotations

import os
import shutil
import sqlite3
from pathlib import Path

import pytest

from services.deliberation.store import SCHEMA_VERSION, Entry, StoreError, UserStore


def filled(path: Path, users: int = 30) -> Path:
    with UserStore(path) as store:
        for i in range(users):
            entries = [Entry("c", "Root", f"[{i},{j}]", "Help", float(j)) for j in range(60)]
            store.commit_update(f"u{i}", entries, {"games": 1}, game=(f"r{i % 3}", {"i": i}))
    assert not path.with_name(path.name + "-wal").exists()  # a clean close checkpoints and removes it
    return path


def refused(path: Path, match: str | None = None, **kwargs: object) -> StoreError:
    with pytest.raises(StoreError, match=match) as caught:
        UserStore(path, **kwargs).open()
    assert str(path) in str(caught.value)
    return caught.value


def test_a_file_that_is_not_sqlite_is_refused_and_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "users.db"
    content = b"these are my notes, not a database\n" * 200
    path.write_bytes(content)
    refused(path, "not an SQLite database")
    assert path.read_bytes() == content


def test_another_applications_sqlite_file_is_refused_and_left_alone(tmp_path: Path) -> None:
    path = tmp_path / "users.db"
    conn = sqlite3.connect(path)
    conn.execute("CREATE TABLE photos (name TEXT)")
    conn.commit()
    conn.close()
    before = path.read_bytes()
    refused(path, "not a Brian user store")
    assert path.read_bytes() == before


@pytest.mark.parametrize("tables", [True, False])
def test_a_file_with_a_schema_version_but_not_our_application_id_is_refused_and_left_alone(
        tmp_path: Path, tables: bool) -> None:
    # Every Brian store of version 1 or more carries our application id (the first migration
    # step sets it), so a versioned file without it is another program's.
    path = tmp_path / "users.db"
    conn = sqlite3.connect(path)
    if tables:
        conn.execute("CREATE TABLE notes (text TEXT)")
    conn.execute("PRAGMA user_version = 3")
    conn.commit()
    conn.close()
    before = path.read_bytes()
    refused(path, "not a Brian user store")
    assert path.read_bytes() == before
    assert not path.with_name(path.name + "-wal").exists()  # not switched to WAL either


def test_a_file_from_a_newer_schema_is_refused(tmp_path: Path) -> None:
    path = filled(tmp_path / "users.db", users=2)
    conn = sqlite3.connect(path)
    conn.execute(f"PRAGMA user_version = {SCHEMA_VERSION + 1}")
    conn.commit()
    conn.close()
    error = refused(path, rf"schema version {SCHEMA_VERSION + 1} is newer")
    assert "upgrade" in str(error)
    refused(path, "newer", readonly=True)


@pytest.mark.parametrize("cut", ["10", "100", "1 page", "1 page + 10", "half", "all but 1 page", "all but 1 byte"])
def test_a_truncated_file_is_refused(tmp_path: Path, cut: str) -> None:
    original = filled(tmp_path / "original.db")
    size = original.stat().st_size
    keep = {"10": 10, "100": 100, "1 page": 4096, "1 page + 10": 4106, "half": size // 2,
            "all but 1 page": size - 4096, "all but 1 byte": size - 1}[cut]
    path = tmp_path / "users.db"
    shutil.copy(original, path)
    os.truncate(path, keep)
    refused(path)
    refused(path, readonly=True)


def test_a_damaged_page_is_found_by_the_check_on_open(tmp_path: Path) -> None:
    path = filled(tmp_path / "users.db")
    size = path.stat().st_size
    with open(path, "r+b") as handle:  # overwrite the middle of the file with garbage
        handle.seek(size // 2)
        handle.write(b"\xff" * 4096)
    refused(path, "damaged")


def test_a_second_writer_is_refused_while_the_first_is_open(tmp_path: Path) -> None:
    path = tmp_path / "users.db"
    with UserStore(path) as first:
        first.commit_update("alice", [])
        refused(path, rf"locked by another writer \(pid {os.getpid()}\)")
        first.commit_update("alice", [])  # the refused open did not disturb the first
    with UserStore(path) as second:
        assert second.load("alice").seq == 2


def test_a_reader_needs_an_existing_file_and_cannot_write(tmp_path: Path) -> None:
    path = tmp_path / "users.db"
    refused(path, "no such user store", readonly=True)
    assert not path.exists()
    filled(path, users=1)
    with UserStore(path, readonly=True) as reader:
        assert reader.load("u0").seq == 1
        for write in (lambda: reader.commit_update("u0", []), lambda: reader.reset("u0"),
                      lambda: reader.delete("u0"), lambda: reader.clear_game("r0")):
            with pytest.raises(StoreError, match="read-only"):
                write()
        assert reader.load("u0").seq == 1


def test_an_empty_file_is_a_new_store(tmp_path: Path) -> None:
    # What SQLite itself does, and what a kill between creating the file and the first
    # migration leaves behind; it must open, not be refused.
    path = tmp_path / "users.db"
    path.touch()
    with UserStore(path) as store:
        assert store.stats()["schema_version"] == SCHEMA_VERSION and store.list_users() == []


def test_a_path_that_cannot_be_a_file_gives_store_error(tmp_path: Path) -> None:
    (tmp_path / "users.db").mkdir()
    refused(tmp_path / "users.db")
    (tmp_path / "plain").write_text("")
    refused(tmp_path / "plain" / "users.db", "cannot open")  # its "directory" is a file


def test_a_person_whose_stored_game_is_unreadable_can_still_be_exported(tmp_path: Path) -> None:
    path = filled(tmp_path / "users.db", users=2)
    conn = sqlite3.connect(path)
    conn.execute("UPDATE active_games SET state = '{\"i\": ' WHERE robot = 'r0'")  # torn by hand
    conn.commit()
    conn.close()
    with UserStore(path) as store:
        doc = store.export("u0")
    assert len(doc["entries"]) == 60  # the learned values are what matters, and they are all there
    assert "not JSON" in doc["active_games"]["r0"]["unreadable"]


def test_a_damaged_file_of_an_older_schema_is_refused_before_it_is_migrated(tmp_path: Path) -> None:
    from tests.unit.store.test_store_migrations import make_v1

    path = tmp_path / "old.db"
    make_v1(path)
    conn = sqlite3.connect(path)
    conn.executemany("INSERT INTO entries VALUES (1, 'v', 'n', ?, '', 1.0)", [(f"[{i}]",) for i in range(3000)])
    conn.commit()
    pages, page_size = (conn.execute(f"PRAGMA {p}").fetchone()[0] for p in ("page_count", "page_size"))
    conn.close()
    with open(path, "r+b") as handle:  # garbage in a page of the entries' tree, not the schema's
        handle.seek((pages // 2) * page_size + 8)
        handle.write(b"\xff" * 192)
    before = path.read_bytes()
    refused(path, "damaged")
    assert path.read_bytes() == before  # not switched to WAL, not migrated: left for recovery
    assert not path.with_name(path.name + "-wal").exists()


def test_a_file_sqlite_can_only_read_is_refused_on_open_not_at_the_first_update(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    path = filled(tmp_path / "users.db", users=2)
    # What SQLite does, without a word, with a file the process may not write (its mode, its
    # owner, a read-only file system): it opens it read-only. (Root writes any file, so the
    # test opens it read-only the way SQLite would.)
    uri = f"{path.resolve().as_uri()}?mode=ro"
    monkeypatch.setattr(UserStore, "_connect", lambda self: sqlite3.connect(
        uri, uri=True, isolation_level=None, check_same_thread=False))
    refused(path, "not writable")
    monkeypatch.undo()
    with UserStore(path) as store:  # nothing was changed by the refused open
        assert store.load("u1") is not None


def test_the_same_file_through_a_symlink_meets_the_same_writer_lock(tmp_path: Path) -> None:
    real = tmp_path / "users.db"
    link = tmp_path / "alias.db"
    with UserStore(real) as first:
        link.symlink_to(real)
        refused(link, "locked by another writer")
        first.commit_update("alice", [])


def test_a_game_that_cannot_be_stored_is_refused_before_the_transaction(tmp_path: Path) -> None:
    with UserStore(tmp_path / "users.db") as store:
        with pytest.raises(ValueError, match="not JSON-serialisable"):
            store.commit_update("alice", [], game=("r1", {"said": "\ud800"}))  # a lone surrogate
        assert store.commit_update("alice", []) == 1  # the store goes on
