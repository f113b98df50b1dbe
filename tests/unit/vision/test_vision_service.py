"""The vision service with the ``sift`` detector, without a network: frame pacing, events, bad input."""

from __future__ import annotations

from pathlib import Path

import numpy as np
import pytest

from common import topics
from common.config import ConfigError, load_config
from common.game import N_CELLS
from common.messages.sim import WorldBoard
from services.vision.config import VisionConfig
from services.vision.service import VisionService

NAMES = ["apple", "bell", "cat", "duck", "fish", "house", "moon", "tree"]


def make(monkeypatch, cache: Path, **env: str) -> VisionService:
    monkeypatch.setenv("BRIAN_VISION__DETECTOR", "sift")
    monkeypatch.setenv("BRIAN_VISION__CACHE_DIR", str(cache))
    for k, v in env.items():
        monkeypatch.setenv(f"BRIAN_VISION__{k.upper()}", v)
    svc = VisionService(load_config(VisionConfig, "vision", profile="test"))
    svc.configure()
    svc.sent = []
    svc.publish = lambda topic, msg, corr=None: svc.sent.append((topic, msg))  # no bus in a unit test
    return svc


def test_the_sift_detector_runs_on_rendered_frames_and_says_what_it_uses(monkeypatch, vision_cache) -> None:
    svc = make(monkeypatch, vision_cache)
    assert svc.backends()["detector"] == "sift" and svc.backends()["source"] == "renderer"
    assert svc.backends()["db"].endswith(".npz") and Path(svc.backends()["db"]).exists()
    assert [t.stream for t, _ in svc._extra_handlers] == ["board"]  # the renderer watches the world


def test_frames_are_paced_by_world_time_but_never_faster_than_max_fps(monkeypatch, vision_cache) -> None:
    svc = make(monkeypatch, vision_cache, frame_rate_hz="15", max_fps="30")
    assert svc.config.common.time_scale == 20.0
    assert svc.frame_period_s() == pytest.approx(1 / 30)
    monkeypatch.setenv("BRIAN_COMMON__TIME_SCALE", "1")
    slow = make(monkeypatch, vision_cache, frame_rate_hz="15", max_fps="30")
    assert slow.frame_period_s() == pytest.approx(1 / 15)
    monkeypatch.setenv("BRIAN_VISION__DETECTOR", "oracle")
    oracle = VisionService(load_config(VisionConfig, "vision", profile="test"))
    oracle.configure()
    assert oracle.frame_period_s() == pytest.approx(1 / 15)  # the oracle is not capped


def test_a_flip_in_the_world_becomes_one_event_with_the_face(monkeypatch, vision_cache) -> None:
    monkeypatch.setenv("BRIAN_COMMON__TIME_SCALE", "1")
    svc = make(monkeypatch, vision_cache, frame_rate_hz="10")
    src = svc.detector.source
    now = [0]
    src._now = lambda: now[0]
    faces = [i // 2 for i in range(N_CELLS)]
    down = ["face_down"] * N_CELLS
    src.on_board(WorldBoard(t_ns=0, faces=faces, face_names=NAMES, states=down))
    for k in range(5):
        now[0] = k * 100_000_000
        svc.frame()
    up = ["face_down"] * N_CELLS
    up[6] = "face_up"
    src.on_board(WorldBoard(t_ns=now[0] + 1, faces=faces, face_names=NAMES, states=up, occluded=[6]))
    src.on_board(WorldBoard(t_ns=now[0] + 600_000_000, faces=faces, face_names=NAMES, states=up))
    for k in range(5, 20):
        now[0] = k * 100_000_000
        svc.frame()
    events = [m for t, m in svc.sent if t is topics.VISION_EVENTS]
    assert [(e.event, e.cells, e.faces) for e in events] == [("card_flipped_up", [6], ["duck"])]
    assert events[0].frame_ns < now[0]  # stamped with the frame's own instant
    boards = [m for t, m in svc.sent if t is topics.VISION_BOARD]
    assert boards[-1].cells[6].state == "face_up" and boards[-1].cells[6].face == "duck"
    assert svc.counters["detector.sift_runs"] >= 3


def _list_header_db(path: Path) -> None:
    np.savez(path, header=np.frombuffer(b'["brian-vision-keypoints", 1]', np.uint8), descriptors=np.zeros((1, 128)),
             points=np.zeros((1, 2)), labels=np.zeros(1, np.int32), back=np.zeros((64, 64), np.uint8))


@pytest.mark.parametrize("write", [lambda p: p.write_bytes(b"garbage"), _list_header_db],
                         ids=["garbage", "list header"])
def test_a_corrupt_database_disables_the_detector_with_a_note_and_the_service_keeps_going(monkeypatch, vision_cache,
                                                                                        tmp_path: Path, write) -> None:
    bad = tmp_path / "bad.npz"
    write(bad)
    svc = make(monkeypatch, vision_cache, db=str(bad))
    assert any("keypoint database unusable" in n and "bad.npz" in n for n in svc.status_notes())
    svc.frame()  # observes nothing, raises nothing
    assert svc.sent == []


def test_a_missing_deck_folder_is_a_note_too(monkeypatch, vision_cache, tmp_path: Path) -> None:
    svc = make(monkeypatch, vision_cache, deck=str(tmp_path / "nodeck"))
    assert any("deck unusable" in n and "nodeck" in n for n in svc.status_notes())


def test_a_missing_camera_is_a_note_and_frames_simply_do_not_come(monkeypatch, vision_cache, tmp_path: Path) -> None:
    svc = make(monkeypatch, vision_cache, source="camera", camera__device=str(tmp_path / "video7"))
    assert svc.detector.source.try_open() is None
    assert any("video7 does not exist" in n for n in svc.status_notes())
    svc.frame()
    assert svc.sent == []


def test_an_unknown_source_name_fails_at_configure_with_the_valid_names(monkeypatch, vision_cache) -> None:
    with pytest.raises(ConfigError, match="frame source backend 'webcam'; valid: camera, images, renderer, video"):
        make(monkeypatch, vision_cache, source="webcam")
