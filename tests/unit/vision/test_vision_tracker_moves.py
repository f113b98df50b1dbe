"""BoardTracker on moves outside the rules of two: a third card, a game that starts under a hand,
a card still believed up whose removal was never seen; and the service publishing what it finds."""

from __future__ import annotations

import pytest

from common import topics
from common.config import load_config
from common.game import N_CELLS
from common.messages.vision import CardEvent, CellObservation
from services.vision.config import VisionConfig
from services.vision.service import VisionService
from services.vision.tracker import BoardEvent, BoardTracker
from tests.unit.vision.test_vision_tracker_grouping import frame as board


def feed(t: BoardTracker, frames: list[list[CellObservation]]) -> list[tuple[str, tuple[int, ...]]]:
    return [(e.event, e.cells) for f in frames for e in t.update(f)]


@pytest.fixture(params=[6, 0], ids=["grouped", "ungrouped"])
def three_up(request) -> BoardTracker:
    """Three cards turned up (a person forgetting the rule of two): cells 0, 1, 2."""
    t = BoardTracker(group_frames=request.param)
    feed(t, [board()] * 3)
    feed(t, [board(up={0: "apple"})] * 3 + [board(up={0: "apple", 1: "bell"})] * 3
         + [board(up={0: "apple", 1: "bell", 2: "cat"})] * 3)
    return t


def _valid(events: list[tuple[str, tuple[int, ...]]]) -> None:
    for name, cells in events:
        assert 1 <= len(cells) <= 2, (name, cells)


# ------------------------------------------------------------------ at most two cards an event


def test_a_third_card_turned_back_after_the_other_two_is_an_event_of_its_own(three_up: BoardTracker) -> None:
    # A turned back first; then B and C together under one hand (s_three_cards.py).
    events = feed(three_up, [board(up={1: "bell", 2: "cat"}, occluded=(0,))] * 3 + [board(occluded=(1, 2))]
                  + [board()] * 8)
    _valid(events)
    assert sorted(c for _, cells in events for c in cells) == [0, 1, 2]
    if three_up.group_frames:
        assert events == [("cards_flipped_back", (0,)), ("cards_flipped_back", (1, 2))]


def test_three_cards_turned_back_in_one_frame_are_two_events(three_up: BoardTracker) -> None:
    events = feed(three_up, [board()] * 8)
    _valid(events)
    assert events == [("cards_flipped_back", (0, 1)), ("cards_flipped_back", (2,))]


def test_three_cards_removed_in_one_frame_pair_the_cards_of_one_face() -> None:
    t = BoardTracker(group_frames=6)
    feed(t, [board()] * 3)
    feed(t, [board(up={0: "apple"})] * 3 + [board(up={0: "apple", 1: "bell"})] * 3
         + [board(up={0: "apple", 1: "bell", 5: "apple"})] * 3)
    events = feed(t, [board(empty=(0, 1, 5))] * 8)
    _valid(events)
    assert events == [("pair_removed", (0, 5)), ("pair_removed", (1,))]


def oracle_service(monkeypatch) -> tuple[VisionService, list]:
    """A configured vision service (oracle detector) whose published messages are recorded."""
    monkeypatch.setenv("BRIAN_VISION__DETECTOR", "oracle")
    svc = VisionService(load_config(VisionConfig, "vision", profile="test"))
    svc.configure()
    sent: list = []
    svc.publish = lambda topic, msg, corr=None: sent.append((topic, msg))
    return svc, sent


def test_the_service_publishes_every_other_event_when_one_cannot_be_sent(monkeypatch) -> None:
    svc, sent = oracle_service(monkeypatch)
    bad = BoardEvent("cards_flipped_back", (0, 1, 2), ("a", "b", "c"), 0.9)  # three cells: refused
    good = BoardEvent("card_flipped_up", (4,), ("cat",), 0.9)
    monkeypatch.setattr(svc.tracker, "update", lambda obs: [bad, good])
    svc.detector.observe = lambda: board()
    svc._safe(svc._analyse_frame)
    events = [m for t, m in sent if t is topics.VISION_EVENTS]
    assert [(m.event, m.cells) for m in events] == [("card_flipped_up", [4])]
    assert isinstance(events[0], CardEvent)
    assert svc.counters["handler_errors"] == 0 and svc.counters["events_failed"] == 1
    assert svc.counters["events.card_flipped_up"] == 1 and svc.counters["events.cards_flipped_back"] == 0
    assert any("could not be published" in n and "cards_flipped_back" in n for n in svc.status_notes())


def test_the_service_reports_a_third_card_turned_back_without_losing_an_event(monkeypatch) -> None:
    svc, sent = oracle_service(monkeypatch)
    frames = ([board()] * 5 + [board(up={0: "apple"})] * 4 + [board(up={0: "apple", 1: "bell"})] * 4
              + [board(up={0: "apple", 1: "bell", 2: "cat"})] * 4 + [board(up={1: "bell", 2: "cat"}, occluded=(0,))] * 3
              + [board(occluded=(1, 2))] + [board()] * 6)
    it = iter(frames)
    svc.detector.observe = lambda: next(it, None)
    for _ in frames:
        svc._safe(svc._analyse_frame)
    events = [(m.event, m.cells) for t, m in sent if t is topics.VISION_EVENTS]
    assert events == [("card_flipped_up", [0]), ("card_flipped_up", [1]), ("card_flipped_up", [2]),
                      ("cards_flipped_back", [0]), ("cards_flipped_back", [1, 2])]
    assert svc.counters["handler_errors"] == 0 and svc.status_notes() == []


# ------------------------------------------------------------------ the first sight after a new deal


def test_a_card_turned_up_under_a_hand_resting_on_it_at_the_deal_is_a_flip() -> None:
    t = BoardTracker()
    feed(t, [board(up={3: "moon"})] * 3)  # the previous game's end
    t.reset()  # a new deal: everything face down
    assert feed(t, [board(occluded=(6,))] * 10) == []  # the hand rests on cell 6 from the start
    events = feed(t, [board(up={6: "duck"})] * 3)
    assert events == [("card_flipped_up", (6,))]
    assert feed(t, [board(up={6: "duck", 12: "duck"})] * 3) == [("card_flipped_up", (12,)),
                                                                ("pair_matched", (6, 12))]


def test_the_board_out_of_view_at_the_deal_does_not_lose_the_first_flip() -> None:
    t = BoardTracker()
    t.reset()
    feed(t, [[CellObservation(state="occluded", confidence=0.0)] * N_CELLS] * 5)  # board not found yet
    assert feed(t, [board(up={2: "cat"})] * 3) == [("card_flipped_up", (2,))]
    assert t.inconsistent == 0


def test_without_a_deal_a_card_first_seen_up_after_a_hand_is_the_starting_position() -> None:
    # The service started mid-game (no reset): the board is taken as it is found, even behind a hand.
    t = BoardTracker()
    feed(t, [board(occluded=(6,))] * 5)
    assert feed(t, [board(up={6: "duck"})] * 4) == []
    assert t.believed()[6] == ("face_up", "duck")


def test_after_a_deal_a_card_seen_up_from_the_first_look_is_not_a_flip() -> None:
    # Frames of the previous board still being filmed after the reset: no phantom flip.
    t = BoardTracker()
    t.reset()
    assert feed(t, [board(up={5: "house"}, empty=(7,))] * 4) == []
    assert t.inconsistent == 0


# ------------------------------------------------------------------ a stale face-up belief


def _stale(t: BoardTracker) -> None:
    """A pair of cats matched and removed, one cat never seen empty (glare on the mat, s_stale_up.py)."""
    feed(t, [board()] * 4)
    feed(t, [board(up={0: "cat"})] * 4 + [board(up={0: "cat", 1: "cat"})] * 4)
    assert feed(t, [board(empty=(0,), occluded=(1,))] * 10) == [("pair_removed", (0,))]


def test_a_card_still_believed_up_does_not_hide_the_next_match() -> None:
    t = BoardTracker()
    _stale(t)
    events = feed(t, [board(empty=(0,), occluded=(1,), up={2: "moon"})] * 4
                  + [board(empty=(0,), occluded=(1,), up={2: "moon", 3: "moon"})] * 4)
    assert events == [("card_flipped_up", (2,)), ("card_flipped_up", (3,)), ("pair_matched", (2, 3))]


def test_two_matching_cards_turned_up_together_beside_a_stale_card_are_matched() -> None:
    t = BoardTracker()
    _stale(t)
    events = feed(t, [board(empty=(0,), occluded=(1,), up={2: "moon", 3: "moon"})] * 4)
    assert sorted(events) == [("card_flipped_up", (2,)), ("card_flipped_up", (3,)), ("pair_matched", (2, 3))]


def test_a_third_card_is_not_matched_with_an_older_one() -> None:
    t = BoardTracker()
    feed(t, [board()] * 3)
    events = feed(t, [board(up={0: "apple"})] * 3 + [board(up={0: "apple", 1: "bell"})] * 3
                  + [board(up={0: "apple", 1: "bell", 2: "apple"})] * 3)
    assert [e for e, _ in events] == ["card_flipped_up"] * 3
