"""Cheap per-cell tests on the top-down view: card back, bare mat, and a hand over the cell.

These run before SIFT and decide most cells on their own: a face-down card correlates with the
deck's back, an empty cell is bare mat (smooth, the mat's colour), and a cell mostly covered by
skin is occluded. Only a cell none of them explains is worth SIFT.

The bare-mat test is built not to be fooled by a lamp's glare. A glare spot is light reflected
off the surface (the specular part of the dichromatic reflection model): it adds the lamp's
colour, about white after the camera's white balance, on top of the mat's own colour, and it
varies smoothly across a cell. So the test measures (1) the grey-level spread that remains
after a smooth (quadratic) shading across the cell's centre is taken away, and (2) the colour
with its grey part taken away (each pixel minus the mean of its three channels), which adding
white light does not change, compared with the mat border's: its direction (the hue, which
neither glare nor the strength of the light changes) and its strength relative to the mat's
(which follows the light, so it is only bounded loosely).
"""

from __future__ import annotations

from dataclasses import dataclass

import cv2
import numpy as np

from services.vision.board import TopDown

# Skin in HSV (OpenCV scale: H 0-180, S and V 0-255): reddish-yellow hue and moderate
# saturation. Kept narrow on purpose: a missed hand only costs a SIFT pass, while a card face
# taken for a hand would never be identified.
_SKIN_LO = np.array([0, 64, 60], np.uint8)
_SKIN_HI = np.array([22, 180, 245], np.uint8)
BACK_ANGLES = (-15.0, -10.0, -5.0, 0.0, 5.0, 10.0, 15.0)
# Colour strength (grey levels, without the grey part) below which a colour has no direction
# to speak of: a grey mat (or frame) is compared by the colour's size instead.
_MIN_COLOUR = 8.0
_GREY_SCALE = 64.0
"""On a colourless mat the gap is the colour's size over this: with ``empty_chroma`` 0.15, a bare
cell may carry about 10 grey levels of colour (white balance, vignetting), as the old
chromaticity test allowed (0.05 of the channel sum, about 15 levels on a mid-grey mat)."""


def _colour(px: np.ndarray) -> np.ndarray:
    """Each pixel's colour without its grey part (pixel minus its channel mean): unchanged by
    white light added on top (glare)."""
    px = px.reshape(-1, 3).astype(np.float32)
    return px - px.mean(1, keepdims=True)


def _shading_basis(h: int, w: int) -> tuple[np.ndarray, np.ndarray]:
    """Smooth shading (1, x, y, x², y², xy) over an h x w patch, and its least-squares fit."""
    ys, xs = np.mgrid[0:h, 0:w].astype(np.float32)
    xs, ys = xs / max(1, w - 1) - 0.5, ys / max(1, h - 1) - 0.5
    a = np.stack([np.ones_like(xs), xs, ys, xs * xs, ys * ys, xs * ys], -1).reshape(-1, 6)
    return a, np.linalg.pinv(a).astype(np.float32)


@dataclass(frozen=True)
class CellTests:
    """The cheap test results of one cell.

    Attributes:
        back: Best normalised cross-correlation with the card back (-1..1).
        spread: Grey-level standard deviation of the cell's centre once a smooth (quadratic)
            shading is taken away: texture, not glare or a lighting gradient.
        chroma_gap: Distance between the directions (unit vectors) of the cell centre's median
            colour and the mat border's, both without their grey part (pixel minus its channel
            mean): 0 for the same hue, 2 for opposite ones.
        colour_ratio: Strength of the cell centre's colour (without its grey part) over the mat's.
        skin: Fraction of the cell's square that is skin-coloured.
    """

    back: float
    spread: float
    chroma_gap: float
    skin: float
    colour_ratio: float = 1.0


class CellTester:
    """Runs :class:`CellTests` on cells of a rectified board view."""

    def __init__(self, top: TopDown, back: np.ndarray) -> None:
        """Args:
        top: The rectified view's geometry.
        back: Grey image of the card back (any size; it is scaled to the card).
        """
        self.top = top
        # Half resolution: the back test needs no detail, and it is then 4x cheaper and more
        # tolerant of blur. A bank of rotations: people put cards down askew.
        card = top.card_px / 2
        side = int(round(card * 0.7))
        big = int(round(card * 1.5))
        full = cv2.resize(back, (int(round(card)), int(round(card))), interpolation=cv2.INTER_AREA)
        pad = (big - full.shape[0]) // 2
        canvas = cv2.copyMakeBorder(full, pad, big - full.shape[0] - pad, pad, big - full.shape[1] - pad,
                                    cv2.BORDER_REPLICATE)
        off = (big - side) // 2
        self._backs = []
        for angle in BACK_ANGLES:
            m = cv2.getRotationMatrix2D((big / 2, big / 2), angle, 1.0)
            rot = cv2.warpAffine(canvas, m, (big, big), flags=cv2.INTER_AREA, borderMode=cv2.BORDER_REPLICATE)
            self._backs.append(cv2.GaussianBlur(rot[off:off + side, off:off + side], (0, 0), 0.6))
        self._shading: dict[tuple[int, int], tuple[np.ndarray, np.ndarray]] = {}

    def mat_chroma(self, rect_bgr: np.ndarray) -> np.ndarray:
        """Median colour, without its grey part (see :func:`_colour`), of the mat border, where no
        card lies."""
        top = self.top
        m = int(top.layout.margin_mm * top.px_per_mm)
        n = top.size_px
        q = m // 4
        strips = [rect_bgr[q:m - q, m:n - m], rect_bgr[n - m + q:n - q, m:n - m],
                  rect_bgr[m:n - m, q:m - q].transpose(1, 0, 2), rect_bgr[m:n - m, n - m + q:n - q].transpose(1, 0, 2)]
        px = np.vstack([s.reshape(-1, 3) for s in strips])
        return np.median(_colour(px), axis=0)

    def skin(self, rect_bgr: np.ndarray, cell: int) -> float:
        """Fraction of ``cell``'s square that is skin-coloured."""
        x0, y0, x1, y1 = self.top.cell_box(cell, 0.0)
        hsv = cv2.cvtColor(rect_bgr[y0:y1, x0:x1], cv2.COLOR_BGR2HSV)
        return float(np.count_nonzero(cv2.inRange(hsv, _SKIN_LO, _SKIN_HI))) / max(1, (y1 - y0) * (x1 - x0))

    def test(self, rect_bgr: np.ndarray, rect_grey: np.ndarray, cell: int, mat: np.ndarray) -> CellTests:
        """The cheap tests of ``cell``."""
        x0, y0, x1, y1 = self.top.cell_box(cell, 0.0)
        grey = rect_grey[y0:y1, x0:x1]
        half = cv2.resize(grey, (grey.shape[1] // 2, grey.shape[0] // 2), interpolation=cv2.INTER_AREA)
        back = -1.0
        for tpl in self._backs:
            if half.shape[0] >= tpl.shape[0] and half.shape[1] >= tpl.shape[1]:
                back = max(back, float(cv2.matchTemplate(half, tpl, cv2.TM_CCOEFF_NORMED).max()))
        c = self.top.card_px * 0.3
        cx, cy = (x0 + x1) / 2, (y0 + y1) / 2
        inner = (slice(int(cy - c), int(cy + c)), slice(int(cx - c), int(cx + c)))
        g = rect_grey[inner].astype(np.float32)
        basis = self._shading.get(g.shape)
        if basis is None:
            basis = self._shading[g.shape] = _shading_basis(*g.shape)
        flat = g.reshape(-1)
        spread = float((flat - basis[0] @ (basis[1] @ flat)).std())
        colour = np.median(_colour(rect_bgr[inner]), axis=0)
        gap, ratio = _colour_gap(colour, mat)
        return CellTests(back, spread, gap, self.skin(rect_bgr, cell), ratio)


def _colour_gap(colour: np.ndarray, mat: np.ndarray) -> tuple[float, float]:
    """(direction distance, strength ratio) of ``colour`` against the mat's (see :class:`CellTests`)."""
    n_mat, n = float(np.linalg.norm(mat)), float(np.linalg.norm(colour))
    if n_mat < _MIN_COLOUR:  # a colourless mat: a colourless cell matches it
        return float(np.linalg.norm(colour - mat)) / _GREY_SCALE, 1.0
    if n < _MIN_COLOUR:
        return 2.0, n / n_mat
    return float(np.linalg.norm(colour / n - mat / n_mat)), n / n_mat
