"""BoardTracker with ``group_frames``: the two cards of one move make one event, even when a hand
hides one of them for a frame or two (what the service uses; the default, 0, is unchanged)."""

from __future__ import annotations

import random

import pytest

from common.game import DEFAULT_FACE_NAMES, N_CELLS, Board, CellState, FlipUp, apply_move
from common.messages.vision import CellObservation
from common.sim import SimulatedPerson, load_profile
from services.vision.filming import expected_events
from services.vision.tracker import BoardEvent, BoardTracker


def frame(up: dict[int, str] | None = None, empty: tuple[int, ...] = (), occluded: tuple[int, ...] = ()) -> list:
    up = up or {}
    out = []
    for i in range(N_CELLS):
        if i in occluded:
            out.append(CellObservation(state="occluded", confidence=0.0))
        elif i in up:
            out.append(CellObservation(state="face_up", face=up[i], confidence=0.9))
        else:
            out.append(CellObservation(state="empty" if i in empty else "face_down", confidence=0.9))
    return out


def feed(t: BoardTracker, frames: list) -> list[list[BoardEvent]]:
    return [t.update(f) for f in frames]


@pytest.fixture
def tracker() -> BoardTracker:
    t = BoardTracker(stable_frames=3, group_frames=3)
    feed(t, [frame()] * 3)
    return t


def test_a_pair_removed_while_a_hand_hides_one_card_for_a_frame_is_one_event(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple", 8: "apple"})] * 3)
    events = [e for es in feed(tracker, [frame(empty=(0, 8), occluded=(8,))] + [frame(empty=(0, 8))] * 4) for e in es]
    assert [(e.event, set(e.cells), e.faces) for e in events] == [("pair_removed", {0, 8}, ("apple", "apple"))]


def test_a_pair_flipped_back_while_a_hand_hides_one_card_for_a_frame_is_one_event(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple", 9: "bell"})] * 3)
    per_frame = feed(tracker, [frame(occluded=(9,))] + [frame()] * 4)
    events = [e for es in per_frame for e in es]
    assert [(e.event, set(e.cells)) for e in events] == [("cards_flipped_back", {0, 9})]
    assert dict(zip(events[0].cells, events[0].faces, strict=True)) == {0: "apple", 9: "bell"}


def test_one_card_turned_back_while_the_other_stays_up_is_reported_without_waiting(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple", 9: "bell"})] * 3)
    per_frame = feed(tracker, [frame(up={9: "bell"})] * 4)
    assert [[(e.event, e.cells) for e in es] for es in per_frame] == [[], [], [("cards_flipped_back", (0,))], []]


def test_the_wait_for_the_other_card_lasts_at_most_group_frames(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple", 9: "bell"})] * 3)
    per_frame = feed(tracker, [frame(occluded=(9,))] * 8)
    firsts = [i for i, es in enumerate(per_frame) if es]
    assert firsts == [2 + 3]  # confirmed on the 3rd frame, then 3 frames of waiting
    assert [(e.event, e.cells) for e in per_frame[5]] == [("cards_flipped_back", (0,))]


def test_a_flip_up_flushes_a_waiting_event_first(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple", 9: "bell"})] * 3)
    events = [e for es in feed(tracker, [frame(up={4: "cat"}, occluded=(9,))] * 3) for e in es]
    assert [e.event for e in events] == ["cards_flipped_back", "card_flipped_up"]


def test_reset_drops_a_waiting_event(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple", 9: "bell"})] * 3)
    feed(tracker, [frame(occluded=(9,))] * 3)
    tracker.reset()
    assert [e for es in feed(tracker, [frame()] * 6) for e in es] == []


def _play(seed: int, cam: random.Random) -> tuple[list, list]:
    rng = random.Random(seed)
    board = Board.deal(rng)
    person = SimulatedPerson(load_profile("default"), board, rng)
    t = BoardTracker(stable_frames=3, group_frames=6)
    replay = Board(board.faces)
    names = DEFAULT_FACE_NAMES

    def film(hand: tuple[int, ...] = ()) -> list[BoardEvent]:
        obs = []
        for i, s in enumerate(replay.states):
            if i in hand:
                obs.append(CellObservation(state="occluded", confidence=0.0))
            elif s is CellState.FACE_UP:
                obs.append(CellObservation(state="face_up", face=names[replay.faces[i]], confidence=0.9))
            else:
                obs.append(CellObservation(state="empty" if s is CellState.REMOVED else "face_down", confidence=0.9))
        return t.update(obs)

    got: list[BoardEvent] = []
    for _ in range(3):
        got += film()
    expected = []
    while not board.is_over:
        for act in person.step(person.next_due()):
            if act.kind != "move":
                continue
            expected += expected_events(replay, act.move)
            apply_move(replay, act.move)
            moved = (act.move.cell,) if isinstance(act.move, FlipUp) else tuple(act.move.cells)
            hidden = {c: cam.randrange(3) for c in moved}  # the hand leaves one card 0-2 frames before the other
            for k in range(3):
                got += film(tuple(c for c in moved if k < hidden[c]))
            for _ in range(4):
                got += film(tuple(random.Random(cam.random()).sample(range(N_CELLS), 3)) if cam.random() < 0.3 else ())
    return expected, got


@pytest.mark.parametrize("seed", range(6))
def test_a_whole_game_with_hands_hiding_either_card_of_a_move_is_reported_exactly(seed: int) -> None:
    expected, got = _play(seed, random.Random(500 + seed))
    assert [(e.event, frozenset(e.cells)) for e in got] == expected


def test_a_card_turned_up_and_taken_away_unseen_is_inferred_from_its_partner(tracker: BoardTracker) -> None:
    """Only a match leaves the board: a face-down card gone with a removed card was its match."""
    feed(tracker, [frame(up={11: "apple"})] * 3)
    events = [e for es in feed(tracker, [frame(up={11: "apple"}, occluded=(1,))] * 2 + [frame(empty=(1, 11))] * 4)
              for e in es]
    assert [(e.event, set(e.cells), set(e.faces)) for e in events] == [
        ("card_flipped_up", {1}, {"apple"}), ("pair_matched", {1, 11}, {"apple"}), ("pair_removed", {1, 11}, {"apple"})]


def test_the_unseen_card_may_show_empty_frames_after_its_partner(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={11: "apple"})] * 3)
    frames = [frame(empty=(11,), occluded=(1,))] * 2 + [frame(empty=(1, 11))] * 4  # within group_frames (3)
    events = [e for es in feed(tracker, frames) for e in es]
    assert [(e.event, set(e.cells)) for e in events] == [
        ("card_flipped_up", {1}), ("pair_matched", {1, 11}), ("pair_removed", {1, 11})]


def test_a_face_down_card_gone_with_no_removal_is_counted_not_reported(tracker: BoardTracker) -> None:
    events = [e for es in feed(tracker, [frame(empty=(5,))] * 10) for e in es]
    assert events == [] and tracker.inconsistent == 1
