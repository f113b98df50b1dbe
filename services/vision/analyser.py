"""One frame to 16 cell observations, spending SIFT only on cells that changed.

Per frame: find the board (once, then a periodic check that it has not moved, and at once when
the frame size changes or nearly every cell changes in one frame: a bumped camera), warp the frame
to the top-down view, and shrink the grid to a 12x12-pixel thumbnail per cell. A cell whose
thumbnail differs from the one it had when last analysed has changed. While it is still
moving with a hand in it (its thumbnail also differs from the previous frame's, and some of it
is skin-coloured) it is reported occluded without a look; once it holds still, or the hand has
left it, it is analysed afresh, and so it is for
``hot_frames`` frames more, so the multi-frame consensus gets independent looks at every new
state. Every other cell repeats its last observation. One unchanged cell per
``refresh_every`` frames is re-analysed anyway, which catches slow drift. A fresh analysis runs
the cheap tests first (card back, bare mat, hand) and SIFT only when none of them decides.
"""

from __future__ import annotations

import logging
import time
from collections import Counter
from dataclasses import dataclass

import cv2
import numpy as np

from common.game import COLS, N_CELLS, ROWS
from common.messages.vision import CellObservation
from services.vision.board import BoardLayout, BoardNotFound, BoardPose, MarkerFinder, TopDown, pose_from_corners
from services.vision.cells import CellTester, CellTests
from services.vision.config import BoardSettings, SiftSettings
from services.vision.keypoints import KeypointDB
from services.vision.matcher import CardHit, CardMatcher

log = logging.getLogger(__name__)

THUMB = 12
OCCLUDED = CellObservation(state="occluded", confidence=0.0)
# This many of the 16 cells changing in one frame is the view moving (a bumped camera, the mat
# pushed), not a move of the game: the board is looked for again at once. A hand over the board
# covers 2-6 cells.
MASS_CHANGE_CELLS = 12
# A failed check of a known pose is tried again after this many frames, then twice as late, up
# to ``refresh_frames``.
RECHECK_FRAMES = 5
SEARCH_EVERY_MAX = 16
"""With no board in view, a failed search is tried again after 1, 2, 4, ... up to this many
frames: one search costs about 66 ms at 640x480 (450 ms at 1920x1080), a whole core at 15 Hz."""


class FrameFormatError(ValueError):
    """A frame whose pixel format cannot be analysed."""


def as_bgr(frame: np.ndarray) -> np.ndarray:
    """``frame`` as 8-bit BGR: grey (h, w) or (h, w, 1), BGR, BGRA; 8 or 16 bits per channel
    (16-bit is scaled by 1/256, the full 16-bit range).

    Raises:
        FrameFormatError: Another shape or pixel type.
    """
    if not isinstance(frame, np.ndarray) or frame.size == 0:
        raise FrameFormatError("the frame is empty or not an image")
    if frame.dtype == np.uint16:
        frame = (frame >> 8).astype(np.uint8)
    elif frame.dtype != np.uint8:
        raise FrameFormatError(f"frames of {frame.dtype} pixels are not supported (8- or 16-bit integers only)")
    if frame.ndim == 3 and frame.shape[2] == 1:
        frame = frame[:, :, 0]
    if frame.ndim == 2:
        return cv2.cvtColor(frame, cv2.COLOR_GRAY2BGR)
    if frame.ndim == 3 and frame.shape[2] == 3:
        return frame
    if frame.ndim == 3 and frame.shape[2] == 4:
        return cv2.cvtColor(frame, cv2.COLOR_BGRA2BGR)
    raise FrameFormatError(f"frames of shape {frame.shape} are not supported (grey, BGR or BGRA)")


def layout_of(board: BoardSettings) -> BoardLayout:
    """The mat layout described by the board settings."""
    return BoardLayout(board.card_mm, board.pitch_mm, board.margin_mm, board.marker_mm)


@dataclass
class CellAnalysis:
    """A fresh analysis of one cell, with what decided it (for tests, the CLI and tuning)."""

    observation: CellObservation
    decided_by: str
    tests: CellTests | None = None
    hit: CardHit | None = None


class FrameAnalyser:
    """Turns frames into cell observations (see the module docstring)."""

    def __init__(self, db: KeypointDB, sift: SiftSettings | None = None, board: BoardSettings | None = None) -> None:
        """Args:
        db: The deck's keypoint database.
        sift: Detector thresholds.
        board: Mat layout and how to find it.
        """
        self.db = db
        self.s = sift or SiftSettings()
        self.board = board or BoardSettings()
        self.layout = layout_of(self.board)
        self.top = TopDown(self.layout, self.board.px_per_mm)
        self.matcher = CardMatcher(db, self.s, self.top.card_px)
        self.tester = CellTester(self.top, db.back)
        self.finder = MarkerFinder(self.layout, self.board.min_markers)
        self.fixed_pose = pose_from_corners(self.board.corners_px, self.layout) if self.board.corners_px else None
        self.refresh_frames = 50
        self.counters: Counter[str] = Counter()
        self.board_problem: str | None = "the board has not been looked for yet"
        self.frame_problem: str | None = None
        self._size_note: str | None = None
        self.reset()

    def reset(self) -> None:
        """Forget the board pose and every cell's state (a new camera or a new session)."""
        self.pose: BoardPose | None = self.fixed_pose
        self._ref: list[np.ndarray | None] = [None] * N_CELLS
        self._last: list[CellObservation] = [OCCLUDED] * N_CELLS
        self._hot = [0] * N_CELLS
        self._prev: list[np.ndarray] | None = None
        self._skin_prev = [0.0] * N_CELLS
        self._mat: np.ndarray | None = None
        self._frame = 0
        self._rr = 0
        self._size: tuple[int, int] | None = None  # the frame size the pose belongs to
        self._recheck_at: int | None = None  # a failed check is tried again at this frame
        self._recheck_wait = RECHECK_FRAMES
        self._size_note = None
        self._view_lost = False  # the whole view changed and the board was not found again
        self._search_at = 0  # with no pose: the frame of the next search
        self._search_wait = 1

    # -- the board ---------------------------------------------------------------------------
    def _find_board(self, grey: np.ndarray, periodic: bool) -> None:
        if self.fixed_pose is not None:
            self.board_problem = self._size_note
            return
        try:
            pose = self.finder.find(grey, all_markers=not periodic)
        except BoardNotFound as exc:
            if self.pose is None:
                self.board_problem = f"board not found: {exc}"
                self._search_at = self._frame + self._search_wait
                self._search_wait = min(2 * self._search_wait, SEARCH_EVERY_MAX)
                return
            # The pose found earlier is kept (a hand over a marker is common), but it may be stale.
            self.counters["board_check_failed"] += 1
            self.board_problem = (f"board check failed ({exc}) after the whole view changed (camera moved, or "
                                  "the light?): every cell is occluded until the board is seen again"
                                  if self._view_lost else
                                  f"board check failed ({exc}); the pose found earlier is kept, but the "
                                  "camera or the mat may have moved")
            self._recheck_at = self._frame + self._recheck_wait
            self._recheck_wait = min(max(RECHECK_FRAMES, self.refresh_frames), 2 * self._recheck_wait)
            return
        self._recheck_at, self._recheck_wait = None, RECHECK_FRAMES
        self._search_wait = 1
        shift = pose.shift_px(self.pose, self.layout) if self.pose is not None else 0.0
        if self.pose is not None and pose.markers < self.pose.markers and shift < 8.0:
            # A check with a marker hidden (a hand) fits less well; only a clear move counts then.
            self.board_problem = None
            self.counters["board_checked"] += 1
            return
        if self.pose is None or shift > 2.0:
            if self.pose is not None:
                log.info("the board moved by %.1f px in the frame; re-analysing every cell", shift)
                self.counters["board_moved"] += 1
            else:
                log.info("board found: %d markers, %.2f px rms", pose.markers, pose.rms_px)
            self.pose = pose
            self._ref = [None] * N_CELLS
            self._mat = None
        self.board_problem = None
        self.counters["board_found" if not periodic else "board_checked"] += 1

    # -- a frame -----------------------------------------------------------------------------
    def _convert(self, frame: np.ndarray) -> np.ndarray | None:
        """``frame`` as 8-bit BGR; None (and a problem said once) when it cannot be."""
        try:
            bgr = as_bgr(frame)
        except FrameFormatError as exc:
            self.counters["frames_refused"] += 1
            problem = f"frames refused: {exc}"
            if problem != self.frame_problem:
                log.error("%s", problem)
            self.frame_problem = problem
            return None
        self.frame_problem = None
        return bgr

    def _new_size(self, bgr: np.ndarray) -> None:
        """A frame of another size than the pose's (the camera reopened at another resolution)."""
        size = (int(bgr.shape[1]), int(bgr.shape[0]))
        if self._size is not None and size != self._size:
            self.counters["frame_size_changed"] += 1
            log.warning("the frame size changed from %dx%d to %dx%d", *self._size, *size)
            if self.fixed_pose is None:
                self.pose = None  # found again in this frame
                self._ref = [None] * N_CELLS
                self._prev = None
                self._mat = None
            else:
                self._size_note = (f"the frame size changed from {self._size[0]}x{self._size[1]} to "
                                   f"{size[0]}x{size[1]}: the saved board corners (vision.board.corners_px) "
                                   "may not fit it")
                self.board_problem = self._size_note
                self._ref = [None] * N_CELLS
                self._prev = None
                self._mat = None
        self._size = size

    def analyse(self, frame: np.ndarray, full: bool = False) -> list[CellObservation]:
        """The 16 observations of ``frame`` (see :func:`as_bgr` for the pixel formats).

        Args:
            frame: The camera frame.
            full: Analyse every cell afresh (a single image, or after a reset).
        """
        self._frame += 1
        self.counters["frames"] += 1
        bgr = self._convert(frame)
        if bgr is None:
            return [OCCLUDED] * N_CELLS
        self._new_size(bgr)
        checked = False
        if ((self.pose is None and self._frame >= self._search_at) or self._frame % self.refresh_frames == 0
                or (self._recheck_at is not None and self._frame >= self._recheck_at)):
            self._find_board(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), periodic=self.pose is not None)
            checked = True
            if self._view_lost and self.board_problem is None:  # found (or confirmed) again
                self._view_lost = False
                self._ref, self._prev, self._mat = [None] * N_CELLS, None, None  # everything afresh
        if self.pose is None:
            self.counters["frames_without_board"] += 1
            return [OCCLUDED] * N_CELLS
        if self._view_lost:
            self.counters["frames_view_lost"] += 1
            return [OCCLUDED] * N_CELLS
        rect = self.top.warp(bgr, self.pose)
        grey = cv2.cvtColor(rect, cv2.COLOR_BGR2GRAY)
        thumbs = self._thumbs(grey)
        thr = self.s.change_threshold
        if not checked and not full and self.fixed_pose is None:
            moved = sum(ref is not None and float(np.abs(t - ref).mean()) > thr for t, ref in zip(thumbs, self._ref))
            if moved >= MASS_CHANGE_CELLS:
                # The whole view changed at once: the camera was bumped (or the light changed).
                self.counters["board_mass_change"] += 1
                pose = self.pose
                # Until the board is found in this view, the cells at the old pose may be anything
                # (the light off, the camera turned away): nothing is read from them.
                self._view_lost = True
                self._find_board(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), periodic=True)
                if self.board_problem is not None:
                    self.counters["frames_view_lost"] += 1
                    return [OCCLUDED] * N_CELLS
                self._view_lost = False
                if self.pose is not pose:
                    rect = self.top.warp(bgr, self.pose)
                    grey = cv2.cvtColor(rect, cv2.COLOR_BGR2GRAY)
                    thumbs = self._thumbs(grey)
        prev, self._prev = self._prev, thumbs
        todo = []
        for i in range(N_CELLS):
            ref = self._ref[i]
            changed = ref is None or float(np.abs(thumbs[i] - ref).mean()) > thr
            if not changed:
                self._skin_prev[i] = 0.0
            if changed:
                self._hot[i] = self.s.hot_frames
                if ref is not None and prev is not None and not full and self._hand_at_work(rect, i, thumbs, prev):
                    self._last[i] = OCCLUDED
                    self.counters["cells_moving"] += 1
                    continue
                todo.append(i)
            elif full or self._hot[i] > 0:
                self._hot[i] = max(0, self._hot[i] - 1)
                todo.append(i)
        if not todo and self._frame % self.s.refresh_every == 0:
            self._rr = (self._rr + 1) % N_CELLS
            todo.append(self._rr)
        if todo and self._mat is None:
            self._mat = self.tester.mat_chroma(rect)
        for i in todo:
            self._last[i] = self.analyse_cell(rect, grey, i).observation
            self._ref[i] = thumbs[i]
        self.counters["cells_analysed"] += len(todo)
        return list(self._last)

    def _hand_at_work(self, rect: np.ndarray, i: int, thumbs: list[np.ndarray], prev: list[np.ndarray]) -> bool:
        """The cell moved since the previous frame and a hand is (still) in it.

        Skin is judged against the previous frame, not absolutely: when the hand leaves a card,
        the skin fraction drops to the card's own (some faces have skin-like colours), and the
        card is then looked at at once.
        """
        before = self._skin_prev[i]
        self._skin_prev[i] = 0.0
        if float(np.abs(thumbs[i] - prev[i]).mean()) <= self.s.change_threshold:
            return False
        skin = self.tester.skin(rect, i)
        self._skin_prev[i] = skin
        return skin > self.s.skin_moving and skin >= 0.5 * before

    def _thumbs(self, grey: np.ndarray) -> list[np.ndarray]:
        x0, y0, x1, y1 = self.top.grid_box()
        small = cv2.resize(grey[y0:y1, x0:x1], (COLS * THUMB, ROWS * THUMB), interpolation=cv2.INTER_AREA)
        small = small.astype(np.float32)
        return [small[r * THUMB:(r + 1) * THUMB, c * THUMB:(c + 1) * THUMB] for r in range(ROWS) for c in range(COLS)]

    def analyse_cell(self, rect: np.ndarray, grey: np.ndarray, cell: int) -> CellAnalysis:
        """A fresh look at one cell of the rectified view: cheap tests, then SIFT if needed."""
        if self._mat is None:
            self._mat = self.tester.mat_chroma(rect)
        t = self.tester.test(rect, grey, cell, self._mat)
        s = self.s
        if t.skin >= s.skin_occluded:
            return CellAnalysis(OCCLUDED, "hand", t)
        if t.back >= s.back_ncc:
            conf = 0.5 + 0.5 * (t.back - s.back_ncc) / max(1e-6, 1.0 - s.back_ncc)
            return CellAnalysis(CellObservation(state="face_down", confidence=_unit(conf)), "back", t)
        if (t.spread <= s.empty_std and t.chroma_gap <= s.empty_chroma
                and 1.0 / s.empty_colour_ratio <= t.colour_ratio <= s.empty_colour_ratio):
            conf = 0.5 + 0.25 * (1 - t.spread / s.empty_std) + 0.25 * (1 - t.chroma_gap / s.empty_chroma)
            return CellAnalysis(CellObservation(state="empty", confidence=_unit(conf)), "empty", t)
        x0, y0, x1, y1 = self.top.cell_box(cell, 0.15)
        started = time.perf_counter()
        hits = self.matcher.match(grey[y0:y1, x0:x1])
        self.counters["sift_runs"] += 1
        self.counters["sift_us"] += int((time.perf_counter() - started) * 1e6)
        half = self.top.pitch_px / 2
        cx, cy = (v * self.top.px_per_mm for v in self.layout.cell_centre(cell))
        mine = [h for h in hits if abs(h.x + x0 - cx) < half and abs(h.y + y0 - cy) < half]
        if not mine:
            return CellAnalysis(OCCLUDED, "nothing", t)
        best = mine[0]
        return CellAnalysis(CellObservation(state="face_up", face=best.face, confidence=_unit(best.confidence)),
                            "sift", t, best)

    def find_board(self, frame: np.ndarray) -> bool:
        """Look for the board in ``frame`` (if its pose is not known yet); True when it is known."""
        if self.pose is None:
            bgr = self._convert(frame)
            if bgr is None:
                return False
            self._find_board(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), periodic=False)
        return self.pose is not None

    def explain(self, frame: np.ndarray) -> list[CellAnalysis] | None:
        """A fresh analysis of every cell of ``frame`` with what decided each; None without a board."""
        bgr = self._convert(frame)
        if bgr is None or not self.find_board(bgr):
            return None
        rect = self.top.warp(bgr, self.pose)
        grey = cv2.cvtColor(rect, cv2.COLOR_BGR2GRAY)
        self._mat = self.tester.mat_chroma(rect)
        return [self.analyse_cell(rect, grey, i) for i in range(N_CELLS)]


def _unit(x: float) -> float:
    return float(min(1.0, max(0.0, x)))
