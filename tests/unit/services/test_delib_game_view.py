"""GameView (services/deliberation/game_view.py): the robot's board knowledge from card events."""

from __future__ import annotations

import pytest

from common.game import N_CELLS
from common.messages.vision import CardEvent, CellObservation
from services.deliberation.game_view import GameView


class Table:
    """A hand-driven board that emits the card events vision would, with a matching snapshot."""

    def __init__(self, faces: dict[int, str]) -> None:
        self.faces = faces  # cell -> face, for the cells a test uses
        self.states = ["face_down"] * N_CELLS
        self.view = GameView()

    def _board(self) -> list[CellObservation]:
        return [
            CellObservation(state=s, face=self.faces.get(i) if s == "face_up" else None, confidence=0.9)  # type: ignore[arg-type]
            for i, s in enumerate(self.states)
        ]

    def _event(self, kind: str, cells: list[int], faces: list[str | None]) -> str | None:
        ev = CardEvent(event=kind, cells=cells, faces=faces, confidence=0.9, board=self._board(), frame_ns=0)  # type: ignore[arg-type]
        return self.view.apply(ev)

    def flip(self, cell: int) -> list[str | None]:
        """Flip ``cell`` up; return the outcomes of the event(s) vision sends."""
        self.states[cell] = "face_up"
        outcomes = [self._event("card_flipped_up", [cell], [self.faces[cell]])]
        up = [i for i, s in enumerate(self.states) if s == "face_up"]
        if len(up) == 2 and self.faces[up[0]] == self.faces[up[1]]:
            outcomes.append(self._event("pair_matched", up, [self.faces[c] for c in up]))
        return outcomes

    def back(self, *cells: int) -> str | None:
        for c in cells:
            self.states[c] = "face_down"
        return self._event("cards_flipped_back", list(cells), [self.faces[c] for c in cells])

    def remove(self, a: int, b: int) -> str | None:
        self.states[a] = self.states[b] = "empty"
        return self._event("pair_removed", [a, b], [self.faces[a], self.faces[b]])


FACES = {0: "apple", 8: "apple", 1: "bell", 9: "bell", 2: "cat", 10: "cat", 3: "duck", 11: "duck",
         4: "fish", 12: "fish", 5: "house", 13: "house", 6: "moon", 14: "moon", 7: "tree", 15: "tree"}


@pytest.fixture
def table() -> Table:
    return Table(dict(FACES))


def test_a_fresh_view_knows_nothing_and_no_round_has_been_played() -> None:
    v = GameView()
    assert v.face_up == [] and v.known == {} and v.rounds == 0
    assert v.last_round_matched is None and not v.is_over
    assert v.unseen() == list(range(N_CELLS)) and v.known_pair() is None


def test_the_first_flip_completes_no_round(table: Table) -> None:
    assert table.flip(0) == [None]
    assert table.view.face_up == [0] and table.view.rounds == 0


def test_a_non_matching_second_flip_completes_a_mismatched_round(table: Table) -> None:
    table.flip(0)
    assert table.flip(1) == ["mismatched"]
    v = table.view
    assert (v.rounds, v.mismatches, v.pairs_found, v.last_round_matched) == (1, 1, 0, False)
    assert not v.face_up_match


def test_a_matching_second_flip_completes_a_matched_round_on_pair_matched_only(table: Table) -> None:
    table.flip(0)
    assert table.flip(8) == [None, "matched"]  # the flip itself, then pair_matched
    v = table.view
    assert (v.rounds, v.mismatches, v.last_round_matched) == (1, 0, True)
    assert v.face_up_match
    assert v.pairs_found == 0  # found only once removed


def test_flipping_back_and_removing_complete_no_round(table: Table) -> None:
    table.flip(0)
    table.flip(1)
    assert table.back(0, 1) is None
    assert table.view.face_up == []
    table.flip(0)
    table.flip(8)
    assert table.remove(0, 8) is None
    v = table.view
    assert v.rounds == 2 and v.pairs_found == 1 and v.states[0] == v.states[8] == "empty"


def test_counts_follow_a_sequence_of_rounds(table: Table) -> None:
    for a, b in [(0, 1), (2, 3)]:
        table.flip(a)
        table.flip(b)
        table.back(a, b)
    for a, b in [(0, 8), (1, 9)]:
        table.flip(a)
        table.flip(b)
        table.remove(a, b)
    table.flip(2)
    table.flip(4)
    v = table.view
    assert (v.rounds, v.mismatches, v.pairs_found, v.last_round_matched) == (5, 3, 2, False)


def test_faces_are_known_once_seen_and_kept_after_flipping_back(table: Table) -> None:
    table.flip(0)
    table.flip(1)
    table.back(0, 1)
    v = table.view
    assert v.known == {0: "apple", 1: "bell"}
    assert v.cells_of("apple") == [0] and v.cells_of("cat") == []


def test_a_face_seen_in_the_snapshot_is_learnt_even_without_its_own_event() -> None:
    v = GameView()
    board = [CellObservation(state="face_down", confidence=0.9) for _ in range(N_CELLS)]
    board[5] = CellObservation(state="face_up", face="moon", confidence=0.9)
    board[6] = CellObservation(state="face_up", face="tree", confidence=0.9)
    v.apply(CardEvent(event="card_flipped_up", cells=[6], faces=["tree"], confidence=0.9, board=board, frame_ns=0))
    assert v.known == {5: "moon", 6: "tree"}


def test_cells_of_lists_both_cards_of_a_face_and_drops_removed_ones(table: Table) -> None:
    table.flip(0)
    table.flip(1)
    table.back(0, 1)
    table.flip(8)
    table.flip(9)
    table.back(8, 9)
    assert sorted(table.view.cells_of("apple")) == [0, 8]
    table.flip(0)
    table.flip(8)
    table.remove(0, 8)
    assert table.view.cells_of("apple") == []
    assert sorted(table.view.cells_of("bell")) == [1, 9]


def test_unseen_lists_face_down_cells_never_seen(table: Table) -> None:
    table.flip(0)
    table.flip(1)
    table.back(0, 1)
    table.flip(2)
    assert table.view.unseen() == list(range(3, N_CELLS))


def test_known_pair_finds_two_face_down_cards_known_to_match(table: Table) -> None:
    table.flip(0)
    table.flip(1)
    table.back(0, 1)
    assert table.view.known_pair() is None
    table.flip(8)
    assert table.view.known_pair() is None  # one of them is up: not a face-down pair
    table.flip(2)
    table.back(8, 2)
    assert sorted(table.view.known_pair()) == [0, 8]
    table.flip(0)
    table.flip(8)
    table.remove(0, 8)
    assert table.view.known_pair() is None


def test_the_game_is_over_once_all_eight_pairs_are_removed(table: Table) -> None:
    for face_cell in range(8):
        assert not table.view.is_over
        table.flip(face_cell)
        table.flip(face_cell + 8)
        table.remove(face_cell, face_cell + 8)
    v = table.view
    assert v.is_over and v.pairs_found == 8 and v.rounds == 8 and v.mismatches == 0


def test_a_pair_removed_in_two_one_card_events_still_counts_one_pair(table: Table) -> None:
    table.flip(0)
    table.flip(8)
    table.states[0] = "empty"
    table._event("pair_removed", [0], ["apple"])
    assert table.view.pairs_found == 0
    table.states[8] = "empty"
    table._event("pair_removed", [8], ["apple"])
    assert table.view.pairs_found == 1 and table.view.face_up == []


def test_a_card_left_face_up_by_an_unseen_removal_does_not_make_the_next_flip_a_mismatch() -> None:
    # Vision missed one card of a removed pair (glare on the bare mat): it still believes it up.
    table = Table({0: "cat", 1: "cat", 2: "sun", 3: "sun", 4: "moon", 5: "moon"})
    table.flip(0)
    assert table.flip(1)[-1] == "matched"
    table.states[0] = "empty"
    table._event("pair_removed", [0], ["cat"])  # only one card of the pair seen going
    assert table.view.states[1] == "face_up"  # the other is still believed up
    ev = CardEvent(event="card_flipped_up", cells=[2], faces=["sun"], confidence=0.9,  # type: ignore[arg-type]
                   board=table._board(), frame_ns=0)
    table.states[2] = "face_up"
    assert table.view.apply(ev) is None  # the first card of a new round, not a mismatch with 1
    assert table.view.rounds == 1 and table.view.mismatches == 0
    table.states[4] = "face_up"
    ev = CardEvent(event="card_flipped_up", cells=[4], faces=["moon"], confidence=0.9,  # type: ignore[arg-type]
                   board=table._board(), frame_ns=0)
    assert table.view.apply(ev) == "mismatched"  # the new round's second card
    assert table.view.rounds == 2 and table.view.mismatches == 1


def test_the_cards_in_play_leave_out_a_card_an_unseen_removal_left_up() -> None:
    # What the policy's situation and the second-card timer read: the round, not the stale card.
    table = Table({0: "cat", 1: "cat", 2: "sun", 3: "sun"})
    table.flip(0)
    table.flip(1)
    table.states[0] = "empty"
    table._event("pair_removed", [0], ["cat"])  # cell 1 still believed up
    assert table.view.face_up == [1]  # the round that just ended: still in play until the next
    table.states[2] = "face_up"
    table._event("card_flipped_up", [2], ["sun"])
    assert table.view.face_up == [2] and table.view.believed_up == [1, 2]
    table.states[3] = "face_up"
    assert table._event("card_flipped_up", [3], ["sun"]) is None
    assert table._event("pair_matched", [2, 3], ["sun", "sun"]) == "matched"
    assert table.view.face_up == [2, 3] and table.view.face_up_match
