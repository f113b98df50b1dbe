"""The keypoint database file (versioned, refused clearly when bad) and the enrolment report."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest

from services.vision.decks import load_deck
from services.vision.enrol import report
from services.vision.keypoints import DB_VERSION, DBError, KeypointDB, cached_db, enrol
from tests.unit.vision.support import CARD_PX


def test_a_database_survives_a_save_and_load_unchanged(tmp_path: Path, default_db) -> None:
    path = default_db.save(tmp_path / "db.npz")
    back = KeypointDB.load(path)
    assert back.faces == default_db.faces
    assert np.array_equal(back.descriptors, default_db.descriptors)
    assert np.array_equal(back.points, default_db.points) and np.array_equal(back.labels, default_db.labels)
    assert np.array_equal(back.back, default_db.back)
    assert back.meta["deck_digest"] == default_db.meta["deck_digest"]


def test_enrolling_the_same_deck_twice_gives_the_same_database(default_deck, default_db) -> None:
    again = enrol(default_deck, CARD_PX)
    assert np.array_equal(again.descriptors, default_db.descriptors)


def test_every_face_is_enrolled_at_several_scales(default_db) -> None:
    counts = np.bincount(default_db.labels, minlength=8)
    assert counts.min() >= 150, dict(zip(default_db.faces, counts.tolist(), strict=True))


def _good_header(db: KeypointDB) -> dict:
    return {"format": "brian-vision-keypoints", "version": DB_VERSION, "faces": db.faces}


def _write_with_header(path: Path, db: KeypointDB, **header) -> None:
    _write_raw(path, db, {**_good_header(db), **header})


def _write_raw(path: Path, db: KeypointDB, header: object, **arrays: np.ndarray) -> None:
    """``db`` written with any JSON value as its header and any of its arrays replaced."""
    contents = {"descriptors": db.descriptors, "points": db.points, "labels": db.labels, "back": db.back, **arrays}
    np.savez(path, header=np.frombuffer(json.dumps(header).encode(), np.uint8), **contents)


@pytest.mark.parametrize(
    ("make", "message"),
    [
        (lambda p, db: None, "does not exist.*brian vision enroll"),
        (lambda p, db: p.write_bytes(b"\x00garbage" * 50), "not a readable keypoint database"),
        (lambda p, db: p.write_bytes(db.save(p.with_suffix(".tmp.npz")).read_bytes()[:300]), "not a readable"),
        (lambda p, db: np.savez(p, something=np.zeros(3)), "not a Brian keypoint database \\(no 'header'"),
        (lambda p, db: _write_with_header(p, db, format="other"), "not a Brian keypoint database"),
        (lambda p, db: _write_with_header(p, db, version=DB_VERSION + 1), "version 2.*rebuild it"),
        (lambda p, db: _write_with_header(p, db, faces=["one"]), "inconsistent"),
        (lambda p, db: _write_raw(p, db, ["brian-vision-keypoints", 1]), "header is a JSON list, not an object"),
        (lambda p, db: _write_raw(p, db, _good_header(db), back=np.zeros(3, np.uint8)), "card back.*shape \\(3,\\)"),
        (lambda p, db: _write_raw(p, db, _good_header(db), back=np.zeros((0, 0), np.uint8)), "card back.*shape"),
        (lambda p, db: _write_raw(p, db, _good_header(db), descriptors=np.full_like(db.descriptors, np.nan)),
         "not finite"),
        (lambda p, db: _write_raw(p, db, _good_header(db), labels=db.labels.astype(str)), "inconsistent"),
        (lambda p, db: _write_raw(p, db, _good_header(db), back=np.full((64, 64), 40, np.uint8)),
         "card back is plain"),
    ],
    ids=["missing", "garbage", "truncated", "no header", "wrong format", "newer version", "inconsistent",
         "list header", "1-d back", "empty back", "nan descriptors", "text labels", "plain back"],
)
def test_a_bad_database_file_is_refused_with_a_message_naming_it(tmp_path: Path, default_db, make, message) -> None:
    path = tmp_path / "db.npz"
    make(path, default_db)
    with pytest.raises(DBError, match=message) as err:
        KeypointDB.load(path)
    assert "db.npz" in str(err.value)


def test_a_corrupt_cached_database_is_rebuilt(tmp_path: Path, default_deck, default_db) -> None:
    path = cached_db(default_deck, CARD_PX, tmp_path)[1]
    _write_raw(path, default_db, ["brian-vision-keypoints", 1])
    db, again = cached_db(default_deck, CARD_PX, tmp_path)
    assert again == path and np.array_equal(db.descriptors, default_db.descriptors)
    assert KeypointDB.load(path).faces == default_db.faces  # the cache holds a good copy again


def test_the_built_in_decks_enrol_without_a_problem(default_deck, default_db, heldout_deck, heldout_db) -> None:
    for deck, db in ((default_deck, default_db), (heldout_deck, heldout_db)):
        reports = report(deck, db, CARD_PX)
        assert [r.problems for r in reports] == [[]] * 8, [(r.face, r.problems) for r in reports]
        assert all(r.recognised == 4 for r in reports)


def test_enrolment_reports_a_duplicated_face_as_too_alike_and_a_blank_one_as_too_poor(tmp_path: Path,
                                                                                      default_deck) -> None:
    folder = tmp_path / "bad"
    shutil.copytree(default_deck.path, folder)
    shutil.copy(folder / "apple.png", folder / "bell.png")
    cv2.imwrite(str(folder / "moon.png"), np.full((256, 256, 3), 200, np.uint8))
    deck = load_deck(folder)
    reports = {r.face: r for r in report(deck, enrol(deck, CARD_PX), CARD_PX)}
    assert any("too alike bell" in p for p in reports["apple"].problems)
    assert any("too alike apple" in p for p in reports["bell"].problems)
    assert any("too poor in keypoints" in p for p in reports["moon"].problems)
    assert not reports["cat"].problems and not reports["tree"].problems


def test_a_deck_with_a_plain_back_is_refused_at_enrolment(default_deck) -> None:
    import dataclasses

    navy = np.zeros_like(default_deck.back)
    navy[:] = (80, 20, 10)  # a plain navy back: its template would match any cell
    with pytest.raises(DBError, match="card back is plain.*use a back with a pattern"):
        enrol(dataclasses.replace(default_deck, back=navy), CARD_PX)
