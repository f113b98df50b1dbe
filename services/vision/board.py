"""The physical board: its layout in millimetres, finding it in a frame, and the top-down view.

The play mat carries four ArUco markers (OpenCV's ``DICT_4X4_50``, ids 0-3) in its corners,
outside the 4x4 grid. Board coordinates are millimetres with the origin at the mat's top-left
corner as the player sees it: x along the columns (1-4, left to right), y along the rows (A-D,
far to near). A frame is mapped to the board by a homography fitted to the marker corners, so
the camera may look at the table from any side and at a slant; the rest of the pipeline works
on the rectified, top-down view where every cell is the same square.
"""

from __future__ import annotations

from dataclasses import dataclass, field

import cv2
import numpy as np

from common.game import COLS, N_CELLS, ROWS

MARKER_DICT = cv2.aruco.DICT_4X4_50
MARKER_IDS = (0, 1, 2, 3)  # top-left, top-right, bottom-right, bottom-left


@dataclass(frozen=True)
class BoardLayout:
    """Dimensions of the printed play mat (millimetres).

    Attributes:
        card_mm: Side of a (square) card.
        pitch_mm: Distance between the centres of neighbouring cells.
        margin_mm: Mat border around the grid; the markers sit in its corners.
        marker_mm: Side of a marker's black square.
    """

    card_mm: float = 60.0
    pitch_mm: float = 72.0
    margin_mm: float = 40.0
    marker_mm: float = 30.0

    @property
    def size_mm(self) -> float:
        """Side of the (square) mat."""
        return COLS * self.pitch_mm + 2 * self.margin_mm

    def cell_centre(self, cell: int) -> tuple[float, float]:
        """Centre of ``cell`` (row * 4 + column) in board millimetres."""
        r, c = divmod(cell, COLS)
        return (self.margin_mm + (c + 0.5) * self.pitch_mm, self.margin_mm + (r + 0.5) * self.pitch_mm)

    def cell_centres(self) -> np.ndarray:
        """The 16 cell centres, shape (16, 2)."""
        return np.array([self.cell_centre(i) for i in range(N_CELLS)], dtype=np.float64)

    def cell_at(self, x_mm: float, y_mm: float) -> int | None:
        """The cell whose square holds board point (x, y), or None outside the grid."""
        c = int(np.floor((x_mm - self.margin_mm) / self.pitch_mm))
        r = int(np.floor((y_mm - self.margin_mm) / self.pitch_mm))
        if 0 <= r < ROWS and 0 <= c < COLS:
            return r * COLS + c
        return None

    def marker_corners(self, index: int) -> np.ndarray:
        """Board coordinates of marker ``index``'s four corners (ArUco order: TL, TR, BR, BL)."""
        half = self.margin_mm / 2
        far = self.size_mm - half
        cx, cy = [(half, half), (far, half), (far, far), (half, far)][index]
        h = self.marker_mm / 2
        return np.array([[cx - h, cy - h], [cx + h, cy - h], [cx + h, cy + h], [cx - h, cy + h]], dtype=np.float64)

    def outer_corners(self) -> np.ndarray:
        """The mat's corners (TL, TR, BR, BL), shape (4, 2)."""
        s = self.size_mm
        return np.array([[0, 0], [s, 0], [s, s], [0, s]], dtype=np.float64)


class BoardNotFound(RuntimeError):
    """The board's markers are not (all) visible in a frame."""


@dataclass
class BoardPose:
    """Where the board lies in the image: ``image_from_board`` maps millimetres to pixels.

    Attributes:
        image_from_board: 3x3 homography, board millimetres -> image pixels.
        markers: How many markers it was fitted to (0 for a configured calibration).
        rms_px: Reprojection error of the marker corners.
    """

    image_from_board: np.ndarray
    markers: int = 0
    rms_px: float = 0.0

    def project(self, pts_mm: np.ndarray) -> np.ndarray:
        """Board millimetres -> image pixels, shape (N, 2)."""
        p = np.asarray(pts_mm, dtype=np.float64).reshape(-1, 1, 2)
        return cv2.perspectiveTransform(p, self.image_from_board).reshape(-1, 2)

    def shift_px(self, other: BoardPose, layout: BoardLayout) -> float:
        """Largest image displacement of the mat's corners between two poses."""
        a, b = self.project(layout.outer_corners()), other.project(layout.outer_corners())
        return float(np.max(np.linalg.norm(a - b, axis=1)))


@dataclass
class MarkerFinder:
    """Finds the board by its ArUco markers."""

    layout: BoardLayout = field(default_factory=BoardLayout)
    min_markers: int = 3

    def __post_init__(self) -> None:
        dictionary = cv2.aruco.getPredefinedDictionary(MARKER_DICT)
        params = cv2.aruco.DetectorParameters()
        params.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        # Far, blurred or dim markers are found with wider thresholding windows and a lower
        # threshold offset; those settings also find more false candidates, so they are tried
        # only when the defaults do not find the board (finding it is rare: once, then a check).
        wide = cv2.aruco.DetectorParameters()
        wide.cornerRefinementMethod = cv2.aruco.CORNER_REFINE_SUBPIX
        wide.adaptiveThreshWinSizeMax = 53
        wide.adaptiveThreshWinSizeStep = 6
        wide.adaptiveThreshConstant = 3
        self._detectors = [cv2.aruco.ArucoDetector(dictionary, params), cv2.aruco.ArucoDetector(dictionary, wide)]

    def _markers(self, gray: np.ndarray, enough: int) -> dict[int, np.ndarray]:
        found: dict[int, np.ndarray] = {}
        attempts = [(d, gray, 1.0) for d in self._detectors]
        attempts.append((self._detectors[1], cv2.resize(gray, None, fx=2.0, fy=2.0, interpolation=cv2.INTER_CUBIC), 2.0))
        for detector, img, scale in attempts:
            corners, ids, _ = detector.detectMarkers(img)
            if ids is not None:
                for c, i in zip(corners, ids.ravel(), strict=True):
                    if int(i) in MARKER_IDS and int(i) not in found:
                        found[int(i)] = c.reshape(4, 2).astype(np.float64) / scale
            if len(found) >= enough:
                break
        return found

    def find(self, gray: np.ndarray, all_markers: bool = True) -> BoardPose:
        """The board pose in a grey frame.

        Args:
            gray: The frame.
            all_markers: Try every detector setting until all four markers are found (the most
                accurate pose); False stops at ``min_markers`` (a quick check of a known pose).

        Raises:
            BoardNotFound: fewer than ``min_markers`` of the four markers are visible.
        """
        found = self._markers(gray, len(MARKER_IDS) if all_markers else self.min_markers)
        if len(found) < self.min_markers:
            raise BoardNotFound(
                f"{len(found)} of the 4 board markers visible (ids {sorted(found)}); need {self.min_markers}"
            )
        board = np.vstack([self.layout.marker_corners(MARKER_IDS.index(i)) for i in found])
        image = np.vstack([found[i] for i in found]).astype(np.float64)
        h, _ = cv2.findHomography(board, image, 0)
        if h is None:
            raise BoardNotFound("the marker corners do not fit a plane")
        pose = BoardPose(h, markers=len(found))
        pose.rms_px = float(np.sqrt(np.mean(np.sum((pose.project(board) - image) ** 2, axis=1))))
        return pose


def pose_from_corners(corners_px: list[list[float]], layout: BoardLayout) -> BoardPose:
    """A pose from a saved calibration: the image pixels of the mat's four corners (TL, TR, BR, BL).

    Raises:
        ValueError: not four points, or points that do not span a quadrilateral.
    """
    pts = np.asarray(corners_px, dtype=np.float64)
    if pts.shape != (4, 2):
        raise ValueError(f"board corners are four [x, y] points (TL, TR, BR, BL), got shape {pts.shape}")
    if abs(cv2.contourArea(pts.astype(np.float32))) < 100:
        raise ValueError("board corners enclose (almost) no area")
    h = cv2.getPerspectiveTransform(layout.outer_corners().astype(np.float32), pts.astype(np.float32))
    return BoardPose(h.astype(np.float64), markers=0)


@dataclass
class TopDown:
    """The rectified, top-down view of the board at ``px_per_mm``.

    Attributes:
        layout: The mat's dimensions.
        px_per_mm: Scale of the rectified view.
    """

    layout: BoardLayout
    px_per_mm: float = 1.25

    @property
    def size_px(self) -> int:
        """Side of the rectified view."""
        return int(round(self.layout.size_mm * self.px_per_mm))

    @property
    def pitch_px(self) -> float:
        """Cell pitch in the rectified view."""
        return self.layout.pitch_mm * self.px_per_mm

    @property
    def card_px(self) -> float:
        """Card side in the rectified view."""
        return self.layout.card_mm * self.px_per_mm

    def rect_from_image(self, pose: BoardPose) -> np.ndarray:
        """Homography image pixels -> rectified pixels."""
        scale = np.diag([self.px_per_mm, self.px_per_mm, 1.0])
        return scale @ np.linalg.inv(pose.image_from_board)

    def warp(self, image: np.ndarray, pose: BoardPose) -> np.ndarray:
        """The rectified view of ``image``."""
        n = self.size_px
        return cv2.warpPerspective(image, self.rect_from_image(pose), (n, n), flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_REPLICATE)

    def cell_box(self, cell: int, grow: float = 0.0) -> tuple[int, int, int, int]:
        """Pixel box (x0, y0, x1, y1) of ``cell``'s square, grown by ``grow`` pitches on each side."""
        cx, cy = (v * self.px_per_mm for v in self.layout.cell_centre(cell))
        h = self.pitch_px * (0.5 + grow)
        n = self.size_px
        return (max(0, int(round(cx - h))), max(0, int(round(cy - h))),
                min(n, int(round(cx + h))), min(n, int(round(cy + h))))

    def grid_box(self) -> tuple[int, int, int, int]:
        """Pixel box of the whole 4x4 grid."""
        m = self.layout.margin_mm * self.px_per_mm
        return (int(round(m)), int(round(m)), int(round(m + COLS * self.pitch_px)), int(round(m + ROWS * self.pitch_px)))
