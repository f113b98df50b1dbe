"""Finding the mat by its ArUco markers from any side, a saved calibration, and the top-down view."""

from __future__ import annotations

import numpy as np
import pytest

from common.game import N_CELLS
from services.vision.board import BoardLayout, BoardNotFound, BoardPose, MarkerFinder, TopDown, pose_from_corners
from services.vision.config import RendererSettings
from services.vision.render.camera import CameraPose
from services.vision.render.hand import Hand
from tests.unit.vision.support import POSES, dealt, render

LAYOUT = BoardLayout()


@pytest.mark.parametrize("pose", POSES, ids=["robot side", "player's right", "player side rolled", "steep dim"])
def test_the_board_is_found_from_any_side_to_within_a_pixel(default_deck, pose) -> None:
    img, r = render(default_deck, pose, dealt(default_deck, 0), ("face_down",) * N_CELLS)
    found = MarkerFinder(LAYOUT).find(img[..., 1])
    assert found.markers == 4
    true = BoardPose(r.image_from_board)
    assert found.shift_px(true, LAYOUT) < 1.5
    centres = found.project(LAYOUT.cell_centres())
    assert np.abs(centres - true.project(LAYOUT.cell_centres())).max() < 1.0


def test_the_board_is_found_with_one_marker_under_a_hand(default_deck) -> None:
    corner = LAYOUT.marker_corners(2).mean(axis=0)
    img, r = render(default_deck, POSES[0], dealt(default_deck, 0), ("face_down",) * N_CELLS,
                    hands=(Hand(float(corner[0]), float(corner[1])),))
    found = MarkerFinder(LAYOUT).find(img[..., 1])
    assert found.markers == 3
    assert found.shift_px(BoardPose(r.image_from_board), LAYOUT) < 2.0


def test_a_far_blurred_dim_view_is_found_by_the_second_try(default_deck) -> None:
    """Small, soft markers defeat ArUco's default thresholding; the wider settings find them."""
    pose = RendererSettings(tilt_deg=28.0, yaw_deg=165.0, distance_mm=570.0, look_dy_mm=0.0, blur_sigma=1.3,
                            jpeg_quality=57, noise_sigma=2.5, light_gradient=0.58, brightness=0.82)
    img, r = render(default_deck, pose, dealt(default_deck, 0), ("face_down",) * N_CELLS, seed=0)
    found = MarkerFinder(LAYOUT).find(img[..., 1])
    assert found.markers >= 3
    true = BoardPose(r.image_from_board)
    assert np.abs(found.project(LAYOUT.cell_centres()) - true.project(LAYOUT.cell_centres())).max() < 2.0


def test_no_board_in_view_says_how_many_markers_were_seen() -> None:
    with pytest.raises(BoardNotFound, match="0 of the 4 board markers visible"):
        MarkerFinder(LAYOUT).find(np.full((480, 640), 128, np.uint8))


def test_a_saved_calibration_reproduces_the_pose() -> None:
    h = CameraPose().homography((LAYOUT.size_mm / 2, LAYOUT.size_mm / 2))
    truth = BoardPose(h)
    saved = pose_from_corners(truth.project(LAYOUT.outer_corners()).tolist(), LAYOUT)
    assert saved.shift_px(truth, LAYOUT) < 1e-3  # float32 in getPerspectiveTransform
    with pytest.raises(ValueError, match="four"):
        pose_from_corners([[0, 0], [1, 1]], LAYOUT)
    with pytest.raises(ValueError, match="no area"):
        pose_from_corners([[5, 5]] * 4, LAYOUT)


def test_a_camera_straight_above_the_board_centre_sees_it_centred_and_square() -> None:
    pose = BoardPose(CameraPose(tilt_deg=0.0).homography((LAYOUT.size_mm / 2, LAYOUT.size_mm / 2)))
    c = pose.project(LAYOUT.outer_corners())
    assert np.allclose(c.mean(axis=0), (320, 240), atol=1e-6)
    sides = np.linalg.norm(np.roll(c, -1, axis=0) - c, axis=1)
    assert np.allclose(sides, sides[0], rtol=1e-6)


def test_cells_in_board_millimetres_and_in_the_top_down_view_agree() -> None:
    top = TopDown(LAYOUT, 1.25)
    for i in range(N_CELLS):
        x, y = LAYOUT.cell_centre(i)
        assert LAYOUT.cell_at(x, y) == i
        x0, y0, x1, y1 = top.cell_box(i)
        assert abs((x0 + x1) / 2 - x * 1.25) <= 1 and abs((y0 + y1) / 2 - y * 1.25) <= 1
    assert LAYOUT.cell_at(5.0, 5.0) is None
    assert LAYOUT.cell_centre(0) < LAYOUT.cell_centre(3)  # A1 left of A4 ...
    assert LAYOUT.cell_centre(0)[1] < LAYOUT.cell_centre(12)[1]  # ... and row A far from the player
