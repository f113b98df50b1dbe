"""The ``camera`` source: a V4L2 webcam through OpenCV, read by its own thread, latest frame wins.

OpenCV's FFmpeg backend cannot open cameras in the headless wheel, so the device is opened
with ``CAP_V4L2`` (by index or by path such as ``/dev/video0``). A missing or lost camera is
not an error that stops the service: the reader thread reports why in ``problem`` and tries
again every ``reopen_s`` seconds: after a failed open, and after a camera that opened (or had been
delivering) fails to read a frame, whether ``read()`` returns nothing or the driver raises.

A camera that simply stops delivering (a stalled USB camera: OpenCV's ``read()`` blocks) is
reported once no frame has come for ``STALL_S`` seconds (plus two frame periods). OpenCV's V4L2
backend waits ``OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT`` seconds for a frame before ``read()`` fails
(10 by default); we set 2 unless the environment sets it, so a stalled camera is reopened in
seconds. A driver wedged inside ``read()`` for good cannot be interrupted: it stays reported,
and ``close()`` says the reader did not stop.
"""

from __future__ import annotations

import logging
import os
import threading
import time
from collections.abc import Callable
from pathlib import Path

# Read by OpenCV when it opens a V4L2 device; an operator's own value is kept.
os.environ.setdefault("OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT", "2")

import cv2  # noqa: E402

from services.vision.sources.base import Frame, SourceContext

log = logging.getLogger(__name__)
STALL_S = 2.0
"""Seconds without a frame (plus two frame periods) after which a camera counts as stalled."""


def open_camera(device: int | str, width: int, height: int, fps: float, fourcc: str | None) -> cv2.VideoCapture:
    """Open a V4L2 camera and ask for a format; the caller checks ``isOpened()``.

    Raises:
        FileNotFoundError: ``device`` is a path that does not exist.
    """
    dev: int | str = device
    if isinstance(device, str) and device.isdigit():
        dev = int(device)
    if isinstance(dev, str) and not Path(dev).exists():
        raise FileNotFoundError(f"camera device {dev} does not exist")
    cap = cv2.VideoCapture(dev, cv2.CAP_V4L2)
    if cap.isOpened():
        if fourcc:
            cap.set(cv2.CAP_PROP_FOURCC, cv2.VideoWriter_fourcc(*fourcc[:4].ljust(4)))
        cap.set(cv2.CAP_PROP_FRAME_WIDTH, width)
        cap.set(cv2.CAP_PROP_FRAME_HEIGHT, height)
        cap.set(cv2.CAP_PROP_FPS, fps)
        cap.set(cv2.CAP_PROP_BUFFERSIZE, 1)  # keep the driver from queueing stale frames
    return cap


class CameraSource:
    """A webcam (see the module docstring)."""

    def __init__(self, ctx: SourceContext, monotonic: Callable[[], float] = time.monotonic) -> None:
        """Args:
        ctx: The service's context; ``ctx.settings.camera`` says which device and format.
        monotonic: The clock frames are aged by (tests move it by hand).
        """
        self.s = ctx.settings.camera
        self._monotonic = monotonic
        self._since = monotonic()  # the last frame, or when the camera last opened
        self._capturing = False  # a device is open and being read
        self.max_fps: float | None = self.s.fps
        self.problem: str | None = "the camera has not been opened yet"
        self._lock = threading.Lock()
        self._latest: Frame | None = None
        self._returned = -1
        self._stop = threading.Event()
        self._thread: threading.Thread | None = None
        self.frames = 0
        self.failures = 0

    def open(self) -> None:
        """Start the reader thread (it opens the device, and reopens it when lost)."""
        self._thread = threading.Thread(target=self._run, name="camera-reader", daemon=True)
        self._thread.start()

    def _set_problem(self, text: str | None) -> None:
        if text != self.problem and text is not None:
            log.error("camera %s: %s", self.s.device, text)
        elif text is None and self.problem is not None:
            log.info("camera %s: delivering frames", self.s.device)
        self.problem = text

    def try_open(self) -> cv2.VideoCapture | None:
        """One attempt to open the device; on failure the reason is in ``problem``."""
        try:
            cap = open_camera(self.s.device, self.s.width, self.s.height, self.s.fps, self.s.fourcc)
        except FileNotFoundError as exc:
            self.failures += 1
            self._set_problem(f"{exc}; retrying every {self.s.reopen_s:g} s")
            return None
        except Exception as exc:  # noqa: BLE001 - a driver error: said, and tried again
            self.failures += 1
            self._set_problem(f"opening camera {self.s.device!r} failed ({type(exc).__name__}: "
                              f"{_brief(exc)}); retrying every {self.s.reopen_s:g} s")
            return None
        if not cap.isOpened():
            _release(cap)
            self.failures += 1
            self._set_problem(f"could not open camera {self.s.device!r} with V4L2 (no such device, busy, or "
                              f"no permission); retrying every {self.s.reopen_s:g} s")
            return None
        return cap

    def _run(self) -> None:
        cap: cv2.VideoCapture | None = None
        while not self._stop.is_set():
            if cap is None:
                cap = self.try_open()
                if cap is None:
                    self._stop.wait(self.s.reopen_s)
                    continue
                with self._lock:
                    self._since, self._capturing = self._monotonic(), True
            try:
                ok, img = cap.read()
                why = "the camera stopped delivering frames (unplugged, or no signal?)"
            except Exception as exc:  # noqa: BLE001 - the reader thread must not die of a driver error
                ok, img = False, None
                why = f"reading the camera failed ({type(exc).__name__}: {_brief(exc)})"
            if not ok or img is None:
                with self._lock:
                    self._capturing = False
                _release(cap)
                cap = None
                self.failures += 1
                self._set_problem(f"{why}; reopening every {self.s.reopen_s:g} s")
                self._stop.wait(self.s.reopen_s)  # never a tight loop of opens
                continue
            self._set_problem(None)
            with self._lock:
                self.frames += 1
                self._since = self._monotonic()
                self._latest = Frame(img, time.time_ns(), self.frames)
        if cap is not None:
            _release(cap)

    def read(self) -> Frame | None:
        """The newest frame, if it has not been returned before (and a stalled camera reported)."""
        with self._lock:
            f = self._latest
            quiet = self._monotonic() - self._since
            stalled = self._capturing and quiet > STALL_S + 2.0 / self.s.fps
        if stalled and not (self.problem or "").startswith("no frame from the camera"):
            limit = os.environ.get("OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT", "10")
            self._set_problem(f"no frame from the camera for {quiet:.1f} s (stalled?); reopened once OpenCV "
                              f"gives up waiting for one (OPENCV_VIDEOIO_V4L_SELECT_TIMEOUT={limit} s)")
        if f is None or f.index == self._returned:
            return None
        self._returned = f.index
        return f

    def close(self) -> None:
        """Stop the reader and release the device."""
        self._stop.set()
        if self._thread is not None:
            self._thread.join(timeout=5)
            if self._thread.is_alive():
                log.error("camera %s: the reader is stuck in the driver and did not stop; the device may "
                          "stay busy until this process ends", self.s.device)


def _brief(exc: BaseException) -> str:
    lines = [ln.strip() for ln in str(exc).splitlines() if ln.strip()]
    return lines[-1] if lines else ""


def _release(cap: cv2.VideoCapture) -> None:
    try:
        cap.release()
    except Exception:  # noqa: BLE001 - a device already gone
        log.debug("releasing the camera failed", exc_info=True)
