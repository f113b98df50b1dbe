"""The analyser and the frames it is given: pixel formats, a frame size that changes, a bumped
camera, a board check that fails. Rendered frames, seeded."""

from __future__ import annotations

import logging

import cv2
import numpy as np
import pytest

from common import topics
from common.config import load_config
from services.vision.config import RendererSettings, VisionConfig
from services.vision.render.scene import BoardRenderer, Scene
from services.vision.service import VisionService
from services.vision.sources.base import Frame
from services.vision.tracker import BoardTracker
from tests.unit.vision.support import analyser_for, dealt

STATES = tuple("removed" if i in (5, 10) else "face_up" if i == 6 else "face_down" for i in range(16))
TRUTH = ["empty" if s == "removed" else s for s in STATES]


def _states(obs) -> list[str]:
    return [o.state for o in obs]


def _shift(img: np.ndarray, dx: float) -> np.ndarray:
    m = np.float32([[1, 0, dx], [0, 1, 0]])
    return cv2.warpAffine(img, m, (img.shape[1], img.shape[0]), borderMode=cv2.BORDER_REPLICATE)


@pytest.fixture(scope="module")
def scene(default_deck):
    faces = dealt(default_deck, 3)
    return faces, BoardRenderer(default_deck, RendererSettings(), seed=1)


# ------------------------------------------------------------------ pixel formats


@pytest.mark.parametrize("convert", [
    lambda img: cv2.cvtColor(img, cv2.COLOR_BGR2BGRA),
    lambda img: cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)[..., None],
    lambda img: img.astype(np.uint16) * 256,
], ids=["bgra", "grey-h-w-1", "uint16"])
def test_frames_in_other_pixel_formats_are_read_like_bgr(scene, default_db, convert) -> None:
    faces, r = scene
    img = r.frame(Scene(faces, STATES))
    want = analyser_for(default_db).analyse(img)
    got = analyser_for(default_db).analyse(convert(img))
    if convert(img).ndim == 3 and convert(img).shape[2] == 1:
        assert _states(got) == _states(analyser_for(default_db).analyse(cv2.cvtColor(img, cv2.COLOR_BGR2GRAY)))
    else:
        assert _states(got) == _states(want) == TRUTH
    assert got[6].face == faces[6]


def test_a_frame_that_cannot_be_converted_is_refused_once_with_a_reason(scene, default_db, caplog) -> None:
    faces, r = scene
    a = analyser_for(default_db)
    bad = r.frame(Scene(faces, STATES)).astype(np.float32) / 255
    with caplog.at_level(logging.ERROR, logger="services.vision.analyser"):
        for _ in range(3):
            assert _states(a.analyse(bad)) == ["occluded"] * 16
    assert a.frame_problem is not None and "float32" in a.frame_problem
    assert len([r for r in caplog.records if "refused" in r.getMessage()]) == 1
    assert a.counters["frames_refused"] == 3
    assert _states(a.analyse(r.frame(Scene(faces, STATES)))) == TRUTH
    assert a.frame_problem is None


# ------------------------------------------------------------------ the board pose


def test_a_frame_size_change_finds_the_board_again(default_deck, default_db) -> None:
    faces = dealt(default_deck, 3)
    small = BoardRenderer(default_deck, RendererSettings(), seed=1)
    big = BoardRenderer(default_deck, RendererSettings(width=1280, height=960), seed=1)
    a = analyser_for(default_db)
    a.refresh_frames = 75
    t = BoardTracker()
    for _ in range(10):
        assert t.update(a.analyse(small.frame(Scene(faces, STATES)))) == []
    events = []
    for _ in range(20):  # the camera reopened at another resolution; nothing on the board moved
        obs = a.analyse(big.frame(Scene(faces, STATES)))
        events += t.update(obs)
    assert events == [] and t.inconsistent == 0
    assert _states(obs) == TRUTH and obs[6].face == faces[6]
    assert a.counters["frame_size_changed"] == 1 and a.counters["board_found"] == 2


def test_a_bumped_camera_is_noticed_in_the_frame_it_happens(scene, default_db) -> None:
    faces, r = scene
    a = analyser_for(default_db)
    a.refresh_frames = 75
    t = BoardTracker()
    for _ in range(10):
        t.update(a.analyse(r.frame(Scene(faces, STATES))))
    events, seen = [], []
    for _ in range(10):  # 50 px to the side, long before the periodic check
        obs = a.analyse(_shift(r.frame(Scene(faces, STATES)), 50))
        seen.append(_states(obs))
        events += t.update(obs)
    assert a.counters["board_moved"] == 1 and a.counters["board_mass_change"] == 1
    assert seen[0] == TRUTH and all(s == TRUTH for s in seen)
    assert events == [] and t.inconsistent == 0


def test_a_failed_check_of_a_known_pose_is_a_problem_until_the_board_is_seen_again(scene, default_db) -> None:
    faces, r = scene
    a = analyser_for(default_db)
    a.refresh_frames = 75
    img = r.frame(Scene(faces, STATES))
    for _ in range(3):
        a.analyse(img)
    assert a.board_problem is None
    blank = np.full_like(img, 90)  # the lens covered, the camera turned away
    a.analyse(blank)
    assert a.board_problem is not None and "board check failed" in a.board_problem
    assert a.counters["board_check_failed"] == 1
    for _ in range(6):  # the view back: the check is tried again within a few frames
        obs = a.analyse(img)
    assert a.board_problem is None and _states(obs) == TRUTH


def test_a_lost_board_and_refused_frames_are_in_the_service_status(monkeypatch, vision_cache, scene) -> None:
    monkeypatch.setenv("BRIAN_VISION__DETECTOR", "sift")
    monkeypatch.setenv("BRIAN_VISION__CACHE_DIR", str(vision_cache))
    monkeypatch.setenv("BRIAN_COMMON__TIME_SCALE", "1")
    svc = VisionService(load_config(VisionConfig, "vision", profile="test"))
    svc.configure()
    sent = []
    svc.publish = lambda topic, msg, corr=None: sent.append((topic, msg))
    faces, r = scene
    img = r.frame(Scene(faces, STATES))
    frames = iter([img] * 3 + [np.full_like(img, 90)] + [img.astype(np.float32)])

    class Source:
        problem, max_fps = None, 30.0
        n = 0

        def read(self):
            self.n += 1
            return Frame(next(frames), self.n * 66_000_000, self.n)

        def close(self):
            pass

    svc.detector.source = Source()
    for _ in range(4):
        svc._safe(svc._analyse_frame)
    assert any("board check failed" in n for n in svc.status_notes())
    svc._safe(svc._analyse_frame)
    assert any("frames refused" in n for n in svc.status_notes())
    assert svc.counters["handler_errors"] == 0
    assert not [m for t, m in sent if t is topics.VISION_EVENTS]


@pytest.mark.parametrize("lost_view", ["lights off", "lights full on"])
def test_a_grey_camera_whose_whole_view_changes_reports_nothing_until_it_sees_the_board(
        scene, default_db, lost_view: str) -> None:
    # On a colourless view a black (or white) cell can read as the bare mat: before, the cells
    # were read at the old pose anyway, and a face-up card "turned up" as another face, matched
    # and was taken, none of which had happened.
    faces, r = scene
    grey = cv2.cvtColor(r.frame(Scene(faces, STATES)), cv2.COLOR_BGR2GRAY)
    dark = np.zeros_like(grey) if lost_view == "lights off" else np.full_like(grey, 255)
    a, tracker = analyser_for(default_db), BoardTracker()
    events = []
    for frame in [grey] * 6 + [dark] * 30:
        events += tracker.update(a.analyse(frame))
    assert events == []
    assert a.counters["frames_view_lost"] >= 29
    assert "every cell is occluded until the board is seen again" in (a.board_problem or "")
    for _ in range(60):  # the light back: the board is found again, read afresh, and it has not changed
        events += tracker.update(obs := a.analyse(grey))
    assert events == [] and a.board_problem is None and _states(obs) == TRUTH


def test_a_camera_turned_until_too_few_markers_show_reports_no_move(scene, default_deck, default_db) -> None:
    faces, r = scene
    turned = BoardRenderer(default_deck, RendererSettings(look_dx_mm=140.0, distance_mm=400), seed=1)
    a, tracker = analyser_for(default_db), BoardTracker()
    events = []
    for frame in [r.frame(Scene(faces, STATES))] * 6 + [turned.frame(Scene(faces, STATES))] * 30:
        events += tracker.update(a.analyse(frame))
    assert events == [], events


def test_with_no_board_in_view_the_search_backs_off_and_still_finds_it_when_it_comes(scene, default_db) -> None:
    faces, r = scene
    img = r.frame(Scene(faces, STATES))
    a = analyser_for(default_db)
    calls = []
    find = a.finder.find
    a.finder.find = lambda grey, all_markers: calls.append(1) or find(grey, all_markers=all_markers)
    empty_table = np.full_like(img, 120)
    for _ in range(100):
        assert _states(a.analyse(empty_table)) == ["occluded"] * 16
    assert len(calls) <= 12  # 1, 2, 4, 8, then every 16 frames: not one search a frame
    for n in range(1, 18):  # the board is put down: found within the longest wait
        obs = a.analyse(img)
        if a.pose is not None:
            break
    assert a.pose is not None and n <= 17
