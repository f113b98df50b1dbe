"""Whole games across six processes with vision running SIFT on rendered frames of the world.

The simulated world's hands hide every moved card while it moves, and the renderer adds hands
that pass over the board without a move; the published events must still be exactly the
world's moves, on the default deck and on the held-out deck.
"""

from __future__ import annotations

import json
from pathlib import Path

import pytest

from common import topics
from common.messages.system import StatusRequest
from services.vision.decks import resolve_deck
from tests.harness import System
from tests.integration.test_whole_game import expected_events, play_one_game

RECORD = (topics.SIM_ACTS, topics.SIM_BOARD, topics.VISION_EVENTS, topics.VISION_BOARD, topics.DELIB_GAME)
# Half the demo's speed. Vision analyses frames per *world* second, so at 8x it is asked for 120
# SIFT frames a wall second and, sharing 2 cores with five other processes, processes far fewer:
# a card the person turns back after under 2 world seconds (it happens) could fall between the
# frames it got to. At 4x the same game leaves it twice the wall time per world second.
TIME_SCALE = "4"


@pytest.fixture(scope="module")
def vision_cache(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """One cache of generated decks and keypoint databases for the module's systems."""
    return tmp_path_factory.mktemp("vision-cache")


def rendered_system(system_factory, cache: Path, deck: str) -> System:
    faces = resolve_deck(deck, cache).faces
    env = {
        "BRIAN_VISION__DETECTOR": "sift",
        "BRIAN_VISION__SOURCE": "renderer",
        "BRIAN_VISION__FRAME_RATE_HZ": "15",
        "BRIAN_VISION__DECK": deck,
        "BRIAN_VISION__CACHE_DIR": str(cache),
        "BRIAN_COMMON__TIME_SCALE": TIME_SCALE,
        "BRIAN_SIM__FACE_NAMES": json.dumps(faces),
    }
    return system_factory(env=env)


@pytest.mark.timeout(240)
@pytest.mark.parametrize("deck", ["default", "heldout"])
def test_a_rendered_game_seen_through_sift_reports_exactly_the_worlds_moves(system_factory, vision_cache, deck) -> None:
    system = rendered_system(system_factory, vision_cache, deck).start(record=RECORD)
    st = system.bus.query(topics.status_queryable("vision"), system.robot, StatusRequest())
    assert st.backends["detector"] == "sift" and st.backends["source"] == "renderer"

    _, ended = play_one_game(system, timeout=180.0)
    assert ended.reason == "all pairs found"

    boards = system.messages(topics.SIM_BOARD)
    deal = [b for b in boards if all(s == "face_down" for s in b.states)][-1]
    expected = expected_events(system.messages(topics.SIM_ACTS), deal.faces)
    events = system.messages(topics.VISION_EVENTS)
    assert [(e.event, tuple(sorted(e.cells))) for e in events] == expected
    names = deal.face_names
    for e in events:
        assert e.faces == [names[deal.faces[c]] for c in e.cells], e

    # The moves' hands were seen (cells reported occluded), and the world really hid the cards.
    assert any(b.occluded for b in boards)
    assert any(any(c.state == "occluded" for c in b.cells) for b in system.messages(topics.VISION_BOARD))
    status = system.bus.query(topics.status_queryable("vision"), system.robot, StatusRequest())
    assert status.counters["detector.passing_hands"] >= 1
    assert status.counters["tracker.inconsistent"] == 0
    assert not status.notes, status.notes

    codes = system.stop()
    assert codes == {s: 0 for s in system.services}, codes
