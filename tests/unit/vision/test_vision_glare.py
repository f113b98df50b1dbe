"""The bare-mat test under a lamp's glare: bare cells still read empty, cards never do.

The renderer's glare is a soft white spot added on top of the image (a lamp reflected off the
table); the test is built on what such light cannot change (see services/vision/cells.py).
"""

from __future__ import annotations

import numpy as np
import pytest

from common.game import N_CELLS
from services.vision.cells import _colour, _colour_gap
from services.vision.config import RendererSettings, SiftSettings
from services.vision.render.scene import BoardRenderer, Scene
from tests.unit.vision.support import analyser_for, dealt


@pytest.mark.parametrize(("glare", "seed"), [(0.2, 3), (0.35, 2), (0.35, 3), (0.5, 2), (0.5, 3)])
def test_bare_mat_under_a_lamps_glare_reads_empty(default_deck, default_db, glare, seed) -> None:
    # Before: 2-6 of these 16 bare cells were never read empty (s_glare_empty.py).
    r = BoardRenderer(default_deck, RendererSettings(glare=glare), seed=seed)
    img = r.frame(Scene(dealt(default_deck, seed), ("removed",) * N_CELLS))
    cells = analyser_for(default_db).explain(img)
    assert [c.observation.state for c in cells] == ["empty"] * N_CELLS, [
        (i, c.decided_by, round(c.tests.spread, 1), round(c.tests.chroma_gap, 3)) for i, c in enumerate(cells)
        if c.observation.state != "empty"]


@pytest.mark.parametrize("deck_name", ["default", "heldout"])
@pytest.mark.parametrize("glare", [0.0, 0.5])
def test_no_card_is_taken_for_bare_mat_under_glare(request, deck_name, glare) -> None:
    deck = request.getfixturevalue(f"{deck_name}_deck")
    db = request.getfixturevalue(f"{deck_name}_db")
    for seed in (1, 2, 3):
        faces = dealt(deck, seed)
        states = tuple("face_up" if (i + seed) % 2 else "face_down" for i in range(N_CELLS))
        r = BoardRenderer(deck, RendererSettings(glare=glare), seed=seed)
        cells = analyser_for(db).explain(r.frame(Scene(faces, states)))
        assert not [i for i, c in enumerate(cells) if c.observation.state == "empty"]


def test_the_colour_gap_ignores_white_light_added_and_tolerates_dimmer_light() -> None:
    mat = np.array([60.0, 120.0, 50.0])
    mat_colour = _colour(mat[None, :])[0]
    glared = _colour(np.clip(mat + 110.0, 0, 255)[None, :])[0]
    assert _colour_gap(glared, mat_colour) == pytest.approx((0.0, 1.0), abs=1e-6)
    dim = _colour((mat * 0.6)[None, :])[0]
    gap, ratio = _colour_gap(dim, mat_colour)
    assert gap == pytest.approx(0.0, abs=1e-6) and ratio == pytest.approx(0.6)
    skin = _colour(np.array([[120.0, 150.0, 200.0]]))[0]
    assert _colour_gap(skin, mat_colour)[0] > 1.0


def test_a_colourless_mat_is_compared_by_the_colour_s_size() -> None:
    grey = np.zeros(3)
    assert _colour_gap(np.zeros(3), grey)[0] == 0.0
    assert _colour_gap(np.array([20.0, -10.0, -10.0]), grey)[0] > 2 * SiftSettings().empty_chroma  # not the mat


@pytest.mark.parametrize(("mat_bgr", "cell_bgr", "empty"), [
    ((100, 100, 100), (102, 100, 98), True),   # a grey mat, white balance a little off
    ((100, 100, 100), (101, 100, 99), True),
    ((80, 76, 74), (81, 76, 73), True),        # a dark blue-grey mat
    ((100, 100, 100), (90, 100, 130), False),  # something coloured on a grey mat
    ((70, 110, 45), (72, 112, 47), True),      # the green felt
])
def test_a_colourless_mat_tolerates_a_few_grey_levels_of_colour(mat_bgr, cell_bgr, empty) -> None:

    mat = _colour(np.array([mat_bgr], np.uint8))[0]
    cell = _colour(np.array([cell_bgr], np.uint8))[0]
    gap, _ = _colour_gap(cell, mat)
    assert (gap <= SiftSettings().empty_chroma) is empty, gap
