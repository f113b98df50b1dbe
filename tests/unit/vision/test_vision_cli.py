"""``brian vision enroll / detect / calibrate / mat / render``: the offline tools, and their errors."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import cv2
import numpy as np
import pytest
from typer.testing import CliRunner

from common.game import cell_name
from services.vision.board import BoardLayout, BoardPose
from services.vision.cli import app
from tests.unit.vision.support import POSES, dealt, render

runner = CliRunner()
_STATE = {"face_down": "face_down", "face_up": "face_up", "removed": "empty"}


@pytest.fixture(autouse=True)
def _cache(monkeypatch, vision_cache: Path) -> None:
    # The CLI keeps generated decks under $XDG_CACHE_HOME/brian/vision: point it at the test cache.
    link = vision_cache.parent / "xdg"
    (link / "brian").mkdir(parents=True, exist_ok=True)
    if not (link / "brian" / "vision").exists():
        (link / "brian" / "vision").symlink_to(vision_cache)
    monkeypatch.setenv("XDG_CACHE_HOME", str(link))
    monkeypatch.setenv("COLUMNS", "160")


@pytest.fixture(scope="module")
def db_file(tmp_path_factory, default_db) -> Path:
    return default_db.save(tmp_path_factory.mktemp("db") / "default.npz")


def test_enroll_writes_a_database_and_reports_every_face_ok(tmp_path: Path) -> None:
    res = runner.invoke(app, ["enroll", "default", "--out", str(tmp_path / "db.npz")])
    assert res.exit_code == 0, res.output
    assert (tmp_path / "db.npz").exists()
    assert res.output.count(" ok ") == 8 and "descriptors of 8 faces written" in res.output


def test_enroll_strict_refuses_a_deck_with_a_duplicated_face(tmp_path: Path, default_deck) -> None:
    folder = tmp_path / "dup"
    shutil.copytree(default_deck.path, folder)
    shutil.copy(folder / "cat.png", folder / "duck.png")
    res = runner.invoke(app, ["enroll", str(folder), "--strict"])
    assert res.exit_code == 1
    assert "cat: " in res.output and "too alike duck" in res.output and "no database written" in res.output
    assert not (folder / "keypoints.npz").exists()


def test_enroll_names_a_broken_deck(tmp_path: Path) -> None:
    res = runner.invoke(app, ["enroll", str(tmp_path / "missing")])
    assert res.exit_code == 2 and "does not exist" in res.output


def test_detect_prints_one_json_board_per_image_matching_what_was_drawn(tmp_path: Path, default_deck,
                                                                       db_file: Path) -> None:
    faces = dealt(default_deck, 7)
    states = ("face_up", "removed", "face_down", "face_down") * 4
    img, _ = render(default_deck, POSES[1], faces, states, seed=7)
    cv2.imwrite(str(tmp_path / "board.jpg"), img)
    (tmp_path / "broken.png").write_bytes(b"\x89PNG nope")
    res = runner.invoke(app, ["detect", "--db", str(db_file), str(tmp_path / "board.jpg"), str(tmp_path / "broken.png"),
                              "--explain"])
    lines = [json.loads(line) for line in res.stdout.splitlines() if line.startswith("{")]
    assert res.exit_code == 1  # one image could not be read
    board, broken = lines
    assert board["face_up"] == 4 and board["board"]["markers"] == 4
    for i, cell in enumerate(board["cells"]):
        assert cell["cell"] == cell_name(i) and cell["state"] == _STATE[states[i]]
        assert cell["face"] == (faces[i] if states[i] == "face_up" else None)
        assert 0.5 <= cell["confidence"] <= 1.0 and "decided_by" in cell
    assert "cannot read image" in broken["error"] and "broken.png" in broken["error"]


def test_detect_without_the_board_in_view_says_so(tmp_path: Path, db_file: Path) -> None:
    cv2.imwrite(str(tmp_path / "wall.png"), np.full((480, 640, 3), 120, np.uint8))
    res = runner.invoke(app, ["detect", "--db", str(db_file), str(tmp_path / "wall.png")])
    assert res.exit_code == 1
    assert "0 of the 4 board markers visible" in json.loads(res.stdout.splitlines()[-1])["error"]


def test_detect_refuses_a_corrupt_database_naming_it(tmp_path: Path) -> None:
    bad = tmp_path / "bad.npz"
    bad.write_bytes(b"nope")
    res = runner.invoke(app, ["detect", "--db", str(bad), str(tmp_path / "x.png")])
    assert res.exit_code == 2 and "bad.npz" in res.output and "not a readable keypoint database" in res.output


def test_calibrate_prints_the_mat_corners_to_save_and_detect_can_use_them(tmp_path: Path, default_deck,
                                                                        db_file: Path) -> None:
    faces = dealt(default_deck, 8)
    img, r = render(default_deck, POSES[2], faces, ("face_down",) * 16, seed=8)
    cv2.imwrite(str(tmp_path / "cal.png"), img)
    res = runner.invoke(app, ["calibrate", str(tmp_path / "cal.png")])
    assert res.exit_code == 0, res.output
    corners = json.loads(res.stdout.split("corners_px:")[1].strip())
    truth = BoardPose(r.image_from_board).project(BoardLayout().outer_corners())
    assert np.abs(np.array(corners) - truth).max() < 1.5
    res = runner.invoke(app, ["detect", "--db", str(db_file), str(tmp_path / "cal.png"), "--corners", json.dumps(corners)])
    assert json.loads(res.stdout.splitlines()[-1])["board"]["markers"] == 0  # the saved calibration was used


def test_mat_writes_the_printable_mat_at_real_size(tmp_path: Path) -> None:
    res = runner.invoke(app, ["mat", str(tmp_path / "mat.png"), "--dpi", "100"])
    assert res.exit_code == 0, res.output
    img = cv2.imread(str(tmp_path / "mat.png"))
    assert abs(img.shape[1] - 368 / 25.4 * 100) <= 1


def test_render_writes_frames_with_their_truth(tmp_path: Path) -> None:
    res = runner.invoke(app, ["render", str(tmp_path / "out"), "--frames", "2", "--seed", "3"])
    assert res.exit_code == 0, res.output
    truth = json.loads((tmp_path / "out" / "truth.json").read_text())
    assert [t["image"] for t in truth] == ["frame000.png", "frame001.png"] and truth[1]["hand"]


@pytest.mark.parametrize(
    ("args", "message"),
    [
        (["mat", "mat.png", "--dpi", "0"], "--dpi': Input should be greater than or equal to 50"),
        (["mat", "mat.png", "--dpi", "100000"], "--dpi': Input should be less than or equal to 600"),  # 977 GiB
        (["render", "out", "--frames", "-1"], "--frames': Input should be greater than or equal to 1"),
        (["render", "out", "--frames", "0"], "--frames': Input should be greater than or equal to 1"),
        (["render", "out", "--seed", "-1"], "--seed': Input should be greater than or equal to 0"),
        (["grab", "x.png", "--width", "0"], "--width': Input should be greater than or equal to 1"),
        (["grab", "x.png", "--height", "-480"], "--height': Input should be greater than or equal to 1"),
        (["grab", "x.png", "--skip", "-1"], "--skip': Input should be greater than or equal to 0"),
    ],
    ids=["dpi 0", "dpi huge", "frames -1", "frames 0", "seed -1", "width 0", "height -480", "skip -1"],
)
def test_an_out_of_range_option_is_refused_naming_it_and_nothing_is_written(tmp_path: Path, monkeypatch, args,
                                                                            message) -> None:
    monkeypatch.chdir(tmp_path)
    res = runner.invoke(app, args)
    assert res.exit_code == 2, res.output
    assert f"Invalid value for '{message}" in " ".join(res.output.replace("│", " ").split())
    assert res.exception is None or isinstance(res.exception, SystemExit)
    assert list(tmp_path.iterdir()) == []


def test_grab_names_a_missing_camera(tmp_path: Path) -> None:
    res = runner.invoke(app, ["grab", str(tmp_path / "x.png"), "--device", str(tmp_path / "video5")])
    assert res.exit_code == 2 and "video5 does not exist" in res.output
