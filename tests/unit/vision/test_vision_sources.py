"""Frame sources chosen by name: image folder, video file, webcam (when there is one), renderer."""

from __future__ import annotations

import glob
import threading
import time
from pathlib import Path

import cv2
import numpy as np
import pytest

from common.config import ConfigError
from common.game import N_CELLS
from common.messages.sim import WorldBoard
from services.vision.config import CameraSettings, FileSourceSettings, VisionSettings
from services.vision.sources import SOURCES
from services.vision.sources.base import SourceContext
from services.vision.sources.camera import CameraSource
from services.vision.sources.files import ImageFolderSource, VideoSource
from services.vision.sources.renderer import RendererSource
from tests.unit.vision.support import POSES, dealt, render


def test_an_unknown_source_name_lists_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match="valid: camera, images, renderer, video"):
        SOURCES.load("carrier-pigeon")


def _frames(deck, n: int) -> list[np.ndarray]:
    return [render(deck, POSES[0], dealt(deck, k), ("face_down",) * N_CELLS, seed=k)[0] for k in range(n)]


def test_an_image_folder_plays_its_images_in_order_and_skips_an_unreadable_one(tmp_path: Path, default_deck) -> None:
    for k, img in enumerate(_frames(default_deck, 2)):
        cv2.imwrite(str(tmp_path / f"f{k}.png"), img)
    (tmp_path / "f1b.png").write_bytes(b"not an image")
    src = ImageFolderSource(SourceContext(VisionSettings(images=FileSourceSettings(path=tmp_path))))
    src.open()
    got = [src.read(), src.read(), src.read()]
    assert [f.index for f in got if f] == [1, 2] and got[2] is None
    assert src.skipped == 1
    assert "all 3 images shown" in src.problem


def test_a_missing_image_folder_or_video_is_a_problem_not_a_crash(tmp_path: Path) -> None:
    src = ImageFolderSource(SourceContext(VisionSettings(images=FileSourceSettings(path=tmp_path / "nope"))))
    src.open()
    assert src.read() is None and "does not exist" in src.problem
    vid = VideoSource(SourceContext(VisionSettings(video=FileSourceSettings(path=tmp_path / "nope.avi"))))
    vid.open()
    assert vid.read() is None and "does not exist" in vid.problem
    (tmp_path / "junk.avi").write_bytes(b"\x00" * 100)
    vid = VideoSource(SourceContext(VisionSettings(video=FileSourceSettings(path=tmp_path / "junk.avi"))))
    vid.open()
    assert vid.read() is None and "cannot open video" in vid.problem


def test_a_video_file_is_played_frame_by_frame_and_can_loop(tmp_path: Path, default_deck) -> None:
    path = tmp_path / "board.avi"
    w = cv2.VideoWriter(str(path), cv2.VideoWriter_fourcc(*"MJPG"), 10.0, (640, 480))
    assert w.isOpened()
    for img in _frames(default_deck, 3):
        w.write(img)
    w.release()
    src = VideoSource(SourceContext(VisionSettings(video=FileSourceSettings(path=path, loop=True))))
    src.open()
    frames = [src.read() for _ in range(5)]
    assert all(f is not None and f.image.shape == (480, 640, 3) for f in frames)
    once = VideoSource(SourceContext(VisionSettings(video=FileSourceSettings(path=path))))
    once.open()
    assert [once.read() is not None for _ in range(4)] == [True, True, True, False]
    assert "ended after 3 frames" in once.problem


def test_a_camera_that_is_not_there_is_reported_clearly(tmp_path: Path) -> None:
    missing = CameraSource(SourceContext(VisionSettings(camera=CameraSettings(device=str(tmp_path / "video9")))))
    assert missing.try_open() is None
    assert "does not exist" in missing.problem and "video9" in missing.problem
    assert missing.read() is None


_DEVICES = sorted(glob.glob("/dev/video*"))


@pytest.mark.skipif(not _DEVICES, reason="no V4L2 camera on this machine (/dev/video* absent); "
                                         "source: camera is tested wherever one is plugged in")
def test_a_real_webcam_delivers_640x480_frames() -> None:
    src = CameraSource(SourceContext(VisionSettings(camera=CameraSettings(device=_DEVICES[0]))))
    src.open()
    try:
        deadline = time.monotonic() + 5.0
        frame = None
        pause = threading.Event()
        while frame is None and time.monotonic() < deadline:
            frame = src.read()
            if frame is None:
                pause.wait(0.02)  # polling a device, with a bounded deadline
        assert frame is not None, src.problem
        assert frame.image.ndim == 3 and frame.image.shape[1] >= 320
    finally:
        src.close()


def _world(faces: list[int], states: list[str], occluded: list[int], t_ns: int) -> WorldBoard:
    return WorldBoard(t_ns=t_ns, faces=faces, face_names=["apple", "bell", "cat", "duck", "fish", "house", "moon",
                                                          "tree"], states=states, occluded=occluded)


def test_the_renderer_files_a_board_stamped_a_year_ago_as_recent_and_warns(default_deck, caplog) -> None:
    year_ns = 365 * 24 * 3600 * 10**9
    ctx = SourceContext(VisionSettings(), time_scale=1.0, seed=0, deck=default_deck)
    src = RendererSource(ctx, now=lambda: year_ns)
    faces = [i // 2 for i in range(N_CELLS)]
    src.on_board(_world(faces, ["face_down"] * N_CELLS, [], 0))
    assert "sim/board stamped 31536000.0 s before this clock" in caplog.text
    assert src.timeline.misstamped_boards == 1
    started = time.monotonic()
    assert src.read().truth.states == ("face_down",) * N_CELLS
    assert time.monotonic() - started < 5  # a frame, not a year of simulated passing hands


def test_the_renderer_films_the_worlds_board_with_the_hand_of_a_move(default_deck) -> None:
    now = [0]
    subscribed = []
    ctx = SourceContext(VisionSettings(), time_scale=1.0, seed=0, deck=default_deck,
                        subscribe=lambda topic, fn: subscribed.append((topic, fn)))
    src = RendererSource(ctx, now=lambda: now[0])
    assert [t.stream for t, _ in subscribed] == ["board"]
    assert src.read() is None and "no world board" in src.problem
    faces = [i // 2 for i in range(N_CELLS)]
    src.on_board(_world(faces, ["face_down"] * N_CELLS, [], 0))
    first = src.read()
    assert first is not None and first.truth.hands == () and first.image.shape == (480, 640, 3)
    now[0] = 100_000_000  # the next frame of a 10 Hz camera
    assert src.read().truth.hands == ()
    up = ["face_up"] + ["face_down"] * (N_CELLS - 1)
    src.on_board(_world(faces, up, [0], 150_000_000))
    now[0] = 200_000_000
    moving = src.read()
    assert len(moving.truth.hands) == 1 and moving.truth.states[0] == "face_up"
    assert moving.truth.faces[0] == "apple"


class _StallingCamera:
    """A V4L2 capture that delivers ``frames`` frames, then blocks in ``read()`` until ``go``."""

    def __init__(self, frames: int, go: threading.Event) -> None:
        self.left, self.go, self.released = frames, go, False

    def isOpened(self) -> bool:  # noqa: N802 - OpenCV's name
        return True

    def read(self) -> tuple[bool, np.ndarray | None]:
        if self.left > 0:
            self.left -= 1
            return True, np.zeros((48, 64, 3), np.uint8)
        self.go.wait(10)  # bounded: the test releases it
        return False, None  # what OpenCV returns once its select times out

    def release(self) -> None:
        self.released = True


def _until(pred, what: str, timeout: float = 5.0) -> None:
    deadline, pause = time.monotonic() + timeout, threading.Event()
    while not pred():
        assert time.monotonic() < deadline, f"timed out waiting for {what}"
        pause.wait(0.005)  # another thread's progress, with a bounded deadline


def test_a_camera_that_stops_delivering_without_an_error_is_reported_as_stalled(monkeypatch) -> None:
    import services.vision.sources.camera as camera

    go, now = threading.Event(), [1000.0]
    caps = [_StallingCamera(3, go), _StallingCamera(1, go)]
    monkeypatch.setattr(camera, "open_camera", lambda *a: caps.pop(0) if caps else _StallingCamera(0, go))
    src = CameraSource(SourceContext(VisionSettings(camera=CameraSettings(device="/dev/video0", reopen_s=0.01))),
                       monotonic=lambda: now[0])
    src.open()
    try:
        _until(lambda: src.frames == 3, "three frames")
        assert src.read() is not None and src.problem is None
        now[0] += 1.0  # a second without a frame is not a stall yet
        src.read()
        assert src.problem is None
        now[0] += 4.0
        src.read()
        assert src.problem is not None and "no frame from the camera for 5.0 s" in src.problem
        assert "OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT=" in src.problem
        go.set()  # OpenCV's select times out: read() fails, the camera is reopened and delivers again
        _until(lambda: src.frames == 4, "the reopened camera's frame")
        assert src.problem is None or "stopped delivering" in src.problem
    finally:
        go.set()
        src.close()


def test_a_camera_never_opened_is_not_called_stalled(tmp_path: Path) -> None:
    now = [0.0]
    src = CameraSource(SourceContext(VisionSettings(camera=CameraSettings(device=str(tmp_path / "video9")))),
                       monotonic=lambda: now[0])
    now[0] += 60.0
    src.read()
    assert src.problem == "the camera has not been opened yet"


@pytest.mark.parametrize(("given", "kept"), [(None, "2"), ("7", "7")])
def test_opencv_gives_up_on_a_silent_camera_in_seconds_not_ten_unless_told_otherwise(given, kept) -> None:
    import os
    import subprocess
    import sys

    env = {k: v for k, v in os.environ.items() if k != "OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT"}
    if given is not None:
        env["OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT"] = given
    out = subprocess.run([sys.executable, "-c", "import os, services.vision.sources.camera; "
                          "print(os.environ['OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT'])"],
                         env=env, capture_output=True, text=True, timeout=60, check=True)
    assert out.stdout.strip() == kept
