"""The camera source's reader loop with a fake VideoCapture: a camera that opens but delivers no
frame, a driver that raises. The loop runs in the test's thread with a fake stop event that
records the waits, so nothing sleeps and the counts are exact."""

from __future__ import annotations

import numpy as np
import pytest

import services.vision.sources.camera as cam
from services.vision.config import CameraSettings, VisionSettings
from services.vision.sources.base import SourceContext


class _Stop:
    """A stop event that records waits and stops after ``opens_limit`` opens."""

    def __init__(self, opens: list[int], limit: int) -> None:
        self.opens, self.limit, self.waits = opens, limit, []

    def is_set(self) -> bool:
        return self.opens[0] >= self.limit

    def wait(self, timeout: float) -> bool:
        self.waits.append(timeout)
        return self.is_set()

    def set(self) -> None:
        self.limit = 0


def _fake(monkeypatch, reads) -> list[int]:
    opens = [0]

    class FakeCap:
        def __init__(self, *a) -> None:
            opens[0] += 1

        def isOpened(self) -> bool:
            return True

        def set(self, *a) -> bool:
            return True

        def read(self):
            return reads(opens[0])

        def release(self) -> None:
            pass

    monkeypatch.setattr(cam.cv2, "VideoCapture", FakeCap)
    return opens


def _source(reopen_s: float) -> cam.CameraSource:
    return cam.CameraSource(SourceContext(VisionSettings(camera=CameraSettings(device=0, reopen_s=reopen_s))))


def test_a_camera_that_opens_but_delivers_nothing_is_reopened_every_reopen_s(monkeypatch) -> None:
    opens = _fake(monkeypatch, lambda n: (False, None))
    src = _source(2.0)
    src._stop = stop = _Stop(opens, limit=3)
    src._run()
    assert opens[0] == 3 and stop.waits == [2.0, 2.0, 2.0]  # one wait after every failed read
    assert src.failures == 3 and "stopped delivering frames" in src.problem and "2 s" in src.problem


def test_a_driver_error_while_reading_is_reported_and_the_camera_reopened(monkeypatch) -> None:
    frame = np.zeros((480, 640, 3), np.uint8)

    def reads(n: int):
        if n == 1:
            raise cam.cv2.error("VIDIOC_DQBUF: No such device")
        return True, frame

    opens = _fake(monkeypatch, reads)
    src = _source(0.5)
    src._stop = stop = _Stop(opens, limit=2)
    seen = []
    original = src._set_problem

    def record(text):
        seen.append(text)
        original(text)
        if text is None:
            stop.set()  # delivering again: end the test's loop

    src._set_problem = record
    src._run()  # must not raise
    assert any(p and "reading the camera failed" in p and "VIDIOC_DQBUF" in p for p in seen)
    assert stop.waits == [0.5] and opens[0] == 2
    assert src.problem is None and src.frames == 1 and src.read() is not None


def test_a_driver_error_while_opening_is_reported_and_retried(monkeypatch) -> None:
    opens = [0]

    def broken(*a):
        opens[0] += 1
        raise cam.cv2.error("can't open camera by index")

    monkeypatch.setattr(cam.cv2, "VideoCapture", broken)
    src = _source(1.0)
    src._stop = stop = _Stop(opens, limit=2)
    src._run()
    assert opens[0] == 2 and stop.waits == [1.0, 1.0]
    assert "opening camera 0 failed" in src.problem and "retrying every 1 s" in src.problem


@pytest.mark.parametrize("reopen_s", [0.25, 3.0])
def test_the_problem_says_how_often_the_camera_is_tried_again(monkeypatch, reopen_s) -> None:
    opens = _fake(monkeypatch, lambda n: (False, None))
    src = _source(reopen_s)
    src._stop = _Stop(opens, limit=1)
    src._run()
    assert f"every {reopen_s:g} s" in src.problem
