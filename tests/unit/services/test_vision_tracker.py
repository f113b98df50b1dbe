"""BoardTracker (services/vision/tracker.py): multi-frame consensus and the card events it emits."""

from __future__ import annotations

import random

import pytest

from common.game import DEFAULT_FACE_NAMES, N_CELLS, Board, CellState, FlipBack, FlipUp, RemovePair, apply_move
from common.messages.vision import CellObservation
from common.sim import SimulatedPerson, load_profile
from services.vision.tracker import BoardEvent, BoardTracker


def obs(state: str, face: str | None = None, conf: float = 0.9) -> CellObservation:
    return CellObservation(state=state, face=face, confidence=conf)  # type: ignore[arg-type]


def frame(up: dict[int, str] | None = None, empty: tuple[int, ...] = (), occluded: tuple[int, ...] = (),
          low: tuple[int, ...] = (), conf: float = 0.9) -> list[CellObservation]:
    """16 observations: face down unless listed as up (with face), empty, occluded or low-confidence."""
    up = up or {}
    out = []
    for i in range(N_CELLS):
        if i in occluded:
            out.append(obs("occluded", conf=0.0))
        elif i in up:
            out.append(obs("face_up", up[i], conf=0.2 if i in low else conf))
        elif i in empty:
            out.append(obs("empty", conf=0.2 if i in low else conf))
        else:
            out.append(obs("face_down", conf=0.2 if i in low else conf))
    return out


def feed(tracker: BoardTracker, frames: list[list[CellObservation]]) -> list[list[BoardEvent]]:
    return [tracker.update(f) for f in frames]


def flat(per_frame: list[list[BoardEvent]]) -> list[BoardEvent]:
    return [e for evs in per_frame for e in evs]


@pytest.fixture
def tracker() -> BoardTracker:
    """A tracker that has settled on an all-face-down board."""
    t = BoardTracker(stable_frames=3, min_confidence=0.5)
    feed(t, [frame()] * 3)
    return t


# ------------------------------------------------------------------ consensus


def test_first_sight_of_the_board_yields_no_events_even_with_cards_up() -> None:
    t = BoardTracker(stable_frames=3)
    assert flat(feed(t, [frame(up={0: "apple", 8: "apple"}, empty=(3, 11))] * 5)) == []
    assert t.believed()[0] == ("face_up", "apple") and t.believed()[3] == ("empty", None)


def test_nothing_is_believed_before_stable_frames_agree() -> None:
    t = BoardTracker(stable_frames=3)
    feed(t, [frame()] * 2)
    assert t.believed() == [None] * N_CELLS
    t.update(frame())
    assert t.believed() == [("face_down", None)] * N_CELLS


def test_a_flip_is_reported_only_on_the_stable_frames_th_agreeing_frame(tracker: BoardTracker) -> None:
    per_frame = feed(tracker, [frame(up={0: "apple"})] * 4)
    assert [len(e) for e in per_frame] == [0, 0, 1, 0]
    ev = per_frame[2][0]
    assert (ev.event, ev.cells, ev.faces) == ("card_flipped_up", (0,), ("apple",))


@pytest.mark.parametrize("stable", [1, 2, 5])
def test_the_number_of_agreeing_frames_needed_follows_stable_frames(stable: int) -> None:
    t = BoardTracker(stable_frames=stable)
    feed(t, [frame()] * stable)
    per_frame = feed(t, [frame(up={4: "cat"})] * (stable + 2))
    assert [bool(e) for e in per_frame] == [i == stable - 1 for i in range(stable + 2)]


def test_a_single_disagreeing_frame_restarts_the_count(tracker: BoardTracker) -> None:
    frames = [frame(up={0: "apple"})] * 2 + [frame()] + [frame(up={0: "apple"})] * 2
    assert flat(feed(tracker, frames)) == []
    assert tracker.believed()[0] == ("face_down", None)
    assert len(tracker.update(frame(up={0: "apple"}))) == 1


def test_a_flicker_to_another_face_restarts_the_count(tracker: BoardTracker) -> None:
    frames = [frame(up={0: "apple"})] * 2 + [frame(up={0: "bell"})] + [frame(up={0: "apple"})] * 2
    assert flat(feed(tracker, frames)) == []
    events = flat(feed(tracker, [frame(up={0: "apple"})]))
    assert [(e.event, e.faces) for e in events] == [("card_flipped_up", ("apple",))]


def test_occluded_frames_neither_confirm_nor_break_a_change(tracker: BoardTracker) -> None:
    frames = [frame(up={0: "apple"}), frame(occluded=(0,)), frame(occluded=(0,)), frame(up={0: "apple"})]
    per_frame = feed(tracker, frames)
    assert [len(e) for e in per_frame] == [0, 0, 0, 0]  # only two agreeing frames so far
    assert tracker.believed()[0] == ("face_down", None)
    assert len(tracker.update(frame(up={0: "apple"}))) == 1  # the third agreeing one


def test_low_confidence_frames_count_as_occluded(tracker: BoardTracker) -> None:
    frames = [frame(up={0: "apple"}, low=(0,))] * 5  # seen up, but never confidently
    assert flat(feed(tracker, frames)) == []
    assert tracker.believed()[0] == ("face_down", None)
    frames = [frame(up={0: "apple"}), frame(low=(0,)), frame(up={0: "apple"}), frame(up={0: "apple"})]
    assert [len(e) for e in feed(tracker, frames)] == [0, 0, 0, 1]


def test_a_confidence_exactly_at_the_minimum_is_accepted() -> None:
    t = BoardTracker(stable_frames=2, min_confidence=0.5)
    feed(t, [frame(conf=0.5)] * 2)
    assert t.believed() == [("face_down", None)] * N_CELLS


def test_a_passing_hand_yields_no_event_and_keeps_the_believed_board(tracker: BoardTracker) -> None:
    tracker.update(frame(up={0: "apple"}))  # noise: not part of the hand
    before = tracker.believed()
    hand = (0, 1, 4, 5)
    frames = [frame(occluded=hand)] * 4 + [frame(occluded=(1, 2, 5, 6))] * 3 + [frame()] * 3
    assert flat(feed(tracker, frames)) == []
    assert tracker.believed() == before


def test_a_hand_that_hides_a_card_during_its_flip_still_yields_one_event(tracker: BoardTracker) -> None:
    frames = [frame(occluded=(0, 1))] * 3 + [frame(up={0: "apple"})] * 2 + [frame(up={0: "apple"}, occluded=(0,))] * 2
    frames += [frame(up={0: "apple"})] * 4
    events = flat(feed(tracker, frames))
    assert [(e.event, e.cells) for e in events] == [("card_flipped_up", (0,))]


def test_a_frame_of_the_wrong_size_is_refused(tracker: BoardTracker) -> None:
    with pytest.raises(ValueError):
        tracker.update(frame()[:15])


# ------------------------------------------------------------------ events


def test_a_matching_second_flip_emits_the_flip_then_pair_matched_once(tracker: BoardTracker) -> None:
    first = flat(feed(tracker, [frame(up={0: "apple"})] * 3))
    assert [e.event for e in first] == ["card_flipped_up"]
    second = flat(feed(tracker, [frame(up={0: "apple", 8: "apple"})] * 6))
    assert [(e.event, e.cells) for e in second] == [("card_flipped_up", (8,)), ("pair_matched", (0, 8))]
    assert second[1].faces == ("apple", "apple")


def test_a_non_matching_second_flip_emits_no_pair_matched(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple"})] * 3)
    events = flat(feed(tracker, [frame(up={0: "apple", 9: "bell"})] * 6))
    assert [(e.event, e.cells, e.faces) for e in events] == [("card_flipped_up", (9,), ("bell",))]


def test_two_matching_cards_confirmed_in_the_same_frame_emit_pair_matched_once(tracker: BoardTracker) -> None:
    events = flat(feed(tracker, [frame(up={0: "apple", 8: "apple"})] * 6))
    assert sorted(e.event for e in events) == ["card_flipped_up", "card_flipped_up", "pair_matched"]
    assert events[-1].event == "pair_matched"


def test_flipping_an_unmatched_pair_back_emits_one_event_naming_both_cards(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple", 9: "bell"})] * 3)
    events = flat(feed(tracker, [frame()] * 6))
    assert len(events) == 1
    ev = events[0]
    assert ev.event == "cards_flipped_back" and set(ev.cells) == {0, 9}
    assert dict(zip(ev.cells, ev.faces, strict=True)) == {0: "apple", 9: "bell"}


def test_removing_a_pair_emits_pair_removed_once(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple", 8: "apple"})] * 3)
    events = flat(feed(tracker, [frame(empty=(0, 8))] * 6))
    assert [(e.event, set(e.cells), e.faces) for e in events] == [("pair_removed", {0, 8}, ("apple", "apple"))]


def test_a_pair_removed_while_a_hand_hides_one_card_for_a_frame_is_reported_once_with_both_cards(
    tracker: BoardTracker,
) -> None:
    feed(tracker, [frame(up={0: "apple", 8: "apple"})] * 3)
    events = flat(feed(tracker, [frame(empty=(0, 8), occluded=(8,))] + [frame(empty=(0, 8))] * 4))
    assert [(e.event, set(e.cells)) for e in events] == [("pair_removed", {0, 8})]


def test_a_pair_flipped_back_while_a_hand_hides_one_card_for_a_frame_is_reported_once_with_both_cards(
    tracker: BoardTracker,
) -> None:
    feed(tracker, [frame(up={0: "apple", 9: "bell"})] * 3)
    events = flat(feed(tracker, [frame(occluded=(9,))] + [frame()] * 4))
    assert [(e.event, set(e.cells)) for e in events] == [("cards_flipped_back", {0, 9})]


def test_an_event_carries_the_lowest_confidence_of_its_confirming_frames(tracker: BoardTracker) -> None:
    frames = [frame(up={0: "apple"}, conf=c) for c in (0.9, 0.6, 0.8)]
    (ev,) = flat(feed(tracker, frames))
    assert ev.confidence == pytest.approx(0.6)


def test_an_impossible_transition_is_counted_not_reported(tracker: BoardTracker) -> None:
    events = flat(feed(tracker, [frame(empty=(5,))] * 3))  # face down -> empty
    assert events == [] and tracker.inconsistent == 1


# ------------------------------------------------------------------ snapshot, reset


def test_the_snapshot_reports_hidden_cells_as_occluded_and_the_rest_as_believed(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple"})] * 3)
    tracker.update(frame(up={0: "apple"}, occluded=(0, 1), low=(2,)))
    snap = tracker.snapshot()
    assert len(snap) == N_CELLS
    assert [i for i, o in enumerate(snap) if o.state == "occluded"] == [0, 1, 2]
    assert snap[0].confidence > 0  # keeps its last state's confidence
    tracker.update(frame(up={0: "apple"}))
    snap = tracker.snapshot()
    assert (snap[0].state, snap[0].face) == ("face_up", "apple")
    assert all(o.state == "face_down" and o.face is None for o in snap[1:])


def test_the_snapshot_of_a_fresh_tracker_is_all_occluded() -> None:
    assert [o.state for o in BoardTracker().snapshot()] == ["occluded"] * N_CELLS


def test_reset_forgets_the_board_so_the_next_sight_yields_no_events(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple"})] * 3)
    tracker.reset()
    assert tracker.believed() == [None] * N_CELLS
    assert flat(feed(tracker, [frame(up={5: "house"})] * 4)) == []  # a new deal, first sight
    assert flat(feed(tracker, [frame(up={5: "house", 0: "apple"})] * 3))[0].cells == (0,)


def test_reset_drops_a_half_confirmed_change(tracker: BoardTracker) -> None:
    feed(tracker, [frame(up={0: "apple"})] * 2)
    tracker.reset()
    feed(tracker, [frame()] * 3)
    assert flat(feed(tracker, [frame(up={0: "apple"})] * 2)) == []


# ------------------------------------------------------------------ a whole simulated game


def render(board: Board, names: tuple[str, ...], hand: tuple[int, ...] = (), conf: float = 0.9) -> list[CellObservation]:
    """What a perfect camera sees of ``board``, with ``hand`` cells hidden."""
    out = []
    for i, state in enumerate(board.states):
        if i in hand:
            out.append(obs("occluded", conf=0.0))
        elif state is CellState.FACE_UP:
            out.append(obs("face_up", names[board.faces[i]], conf))
        elif state is CellState.REMOVED:
            out.append(obs("empty", conf=conf))
        else:
            out.append(obs("face_down", conf=conf))
    return out


def random_hand(rng: random.Random) -> tuple[int, ...]:
    """A hand over the board: a 2x2 block of cells."""
    r, c = rng.randrange(3), rng.randrange(3)
    return (r * 4 + c, r * 4 + c + 1, (r + 1) * 4 + c, (r + 1) * 4 + c + 1)


def expected_events(board_before: Board, move) -> list[tuple[str, frozenset[int]]]:
    if isinstance(move, FlipUp):
        out = [("card_flipped_up", frozenset({move.cell}))]
        up = board_before.face_up
        if len(up) == 1 and board_before.is_match(up[0], move.cell):
            out.append(("pair_matched", frozenset({up[0], move.cell})))
        return out
    if isinstance(move, FlipBack):
        return [("cards_flipped_back", frozenset(move.cells))]
    assert isinstance(move, RemovePair)
    return [("pair_removed", frozenset(move.cells))]


def play_and_film(seed: int, film) -> tuple[list[tuple[str, frozenset[int]]], list[BoardEvent], Board, BoardTracker]:
    """The default person plays a whole game alone; ``film(tracker, board, moved_cells)`` shows each state.

    Returns the events expected from the person's moves, the tracker's events, the final board
    and the tracker.
    """
    rng = random.Random(seed)
    board = Board.deal(rng)
    person = SimulatedPerson(load_profile("default"), board, rng)
    tracker = BoardTracker(stable_frames=3, min_confidence=0.5)
    replay = Board(board.faces)  # the board as it stood before each move
    assert film(tracker, replay, ()) == []  # the starting position
    expected: list[tuple[str, frozenset[int]]] = []
    got: list[BoardEvent] = []
    n_moves = 0
    while not board.is_over:
        due = person.next_due()
        assert due is not None
        for act in person.step(due):
            if act.kind != "move":
                continue
            n_moves += 1
            expected += expected_events(replay, act.move)
            apply_move(replay, act.move)
            moved = (act.move.cell,) if isinstance(act.move, FlipUp) else tuple(act.move.cells)
            got += film(tracker, replay, moved)
        assert n_moves < 1000
    assert replay.states == board.states
    return expected, got, board, tracker


def hand_on_the_moved_cards(cam: random.Random):
    """Film a move as the simulated world does: the hand over the moved cards for 0-2 frames,
    then the board in clear view; passing hands and low-confidence frames only while nothing changes."""

    def film(tracker: BoardTracker, board: Board, moved: tuple[int, ...]) -> list[BoardEvent]:
        names = DEFAULT_FACE_NAMES
        events: list[BoardEvent] = []
        for _ in range(cam.randrange(3)):
            events += tracker.update(render(board, names, hand=moved))
        for _ in range(3):
            events += tracker.update(render(board, names))
        changes_done = len(events)
        for _ in range(cam.randrange(3)):
            kind = cam.random()
            if kind < 0.5:
                events += tracker.update(render(board, names, hand=random_hand(cam)))
            else:
                events += tracker.update(render(board, names, conf=0.3))  # glare: nothing is sure
            events += tracker.update(render(board, names))
        assert len(events) == changes_done, "a passing hand produced an event"
        return events

    return film


def passing_hand_anytime(cam: random.Random):
    """Film each state with 3 clear frames and, now and then, a passing hand among them."""

    def film(tracker: BoardTracker, board: Board, moved: tuple[int, ...]) -> list[BoardEvent]:
        events: list[BoardEvent] = []
        for _ in range(3):
            if cam.random() < 0.3:
                events += tracker.update(render(board, DEFAULT_FACE_NAMES, hand=random_hand(cam)))
            events += tracker.update(render(board, DEFAULT_FACE_NAMES))
        return events

    return film


def assert_replayed(expected, got, board: Board, tracker: BoardTracker) -> None:
    assert [(e.event, frozenset(e.cells)) for e in got] == expected
    for e in got:
        assert len(e.cells) == len(e.faces)
        assert all(f == DEFAULT_FACE_NAMES[board.faces[c]] for c, f in zip(e.cells, e.faces, strict=True))
    assert sum(e.event == "pair_removed" for e in got) == 8
    assert sum(e.event == "pair_matched" for e in got) == 8
    assert tracker.inconsistent == 0


@pytest.mark.parametrize("seed", range(10))
def test_a_whole_simulated_game_is_reported_exactly_as_the_person_played_it(seed: int) -> None:
    expected, got, board, tracker = play_and_film(seed, hand_on_the_moved_cards(random.Random(1000 + seed)))
    assert_replayed(expected, got, board, tracker)


def test_a_whole_game_filmed_with_a_hand_passing_anytime_is_reported_exactly_as_played() -> None:
    for seed in range(4):
        expected, got, board, tracker = play_and_film(seed, passing_hand_anytime(random.Random(1000 + seed)))
        assert_replayed(expected, got, board, tracker)
