"""Deliberation's knowledge of the game, built only from what vision reports.

It never sees the true deal: a face is known once vision has seen it face up.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from common.game import N_CELLS, N_PAIRS
from common.messages.vision import CardEvent


@dataclass
class GameView:
    """The board as the robot believes it, plus the performance figures of the game so far."""

    states: list[str] = field(default_factory=lambda: ["face_down"] * N_CELLS)
    known: dict[int, str] = field(default_factory=dict)
    pairs_found: int = 0
    mismatches: int = 0
    rounds: int = 0
    last_round_matched: bool | None = None
    flipped: list[int] = field(default_factory=list)
    """Face-up cells in the order they were turned over (the last is the card in hand)."""
    settled: set[int] = field(default_factory=set)
    """Face-up cells whose round is over (matched or mismatched): not part of the next round."""
    last_round: list[int] = field(default_factory=list)
    """The cells of the round that ended last, until the next round's first card is turned."""

    @property
    def believed_up(self) -> list[int]:
        """Every cell believed face up, in the order they were turned over."""
        up = [c for c in self.flipped if self.states[c] == "face_up"]
        return up + [i for i, s in enumerate(self.states) if s == "face_up" and i not in up]

    @property
    def face_up(self) -> list[int]:
        """The cards in play, in the order they were turned over: the round under way, or the one
        that just ended. A card of an older round still believed up (one card of a removal
        vision did not see) is left out: the person has moved on from it."""
        return [c for c in self.believed_up if c not in self.settled or c in self.last_round]

    @property
    def face_up_match(self) -> bool:
        """True when two cards are up and show the same face."""
        up = self.face_up
        return len(up) == 2 and self._same_face(up)

    def _same_face(self, cells: list[int]) -> bool:
        return self.known.get(cells[0]) is not None and self.known.get(cells[0]) == self.known.get(cells[1])

    @property
    def is_over(self) -> bool:
        """All pairs found (or every cell empty)."""
        return self.pairs_found >= N_PAIRS or all(s == "empty" for s in self.states)

    def apply(self, ev: CardEvent) -> str | None:
        """Update from a card event; return the round outcome it completes (``matched``/``mismatched``)."""
        for i, obs in enumerate(ev.board):
            if obs.state == "face_up" and obs.face:
                self.known[i] = obs.face
        if ev.event == "card_flipped_up":
            for cell, face in zip(ev.cells, ev.faces or [None] * len(ev.cells), strict=False):
                self.states[cell] = "face_up"
                self.flipped = [c for c in self.flipped if c != cell] + [cell]
                self.settled.discard(cell)
                if face:
                    self.known[cell] = face
            # The round is the cards turned up since the last one ended: a card left face up by
            # a removal vision did not see is no part of it.
            up = [c for c in self.believed_up if c not in self.settled]
            if len(up) == 1:
                self.last_round = []  # a new round: the last one's cards are out of play
            if len(up) == 2 and not self._same_face(up):
                self.rounds += 1
                self.mismatches += 1
                self.last_round_matched = False
                self.settled.update(up)
                self.last_round = up
                return "mismatched"
        elif ev.event == "pair_matched":
            self.rounds += 1
            self.last_round_matched = True
            self.settled.update(ev.cells)
            self.last_round = list(ev.cells)
            return "matched"
        elif ev.event == "cards_flipped_back":
            for cell in ev.cells:
                self.states[cell] = "face_down"
                self.settled.discard(cell)
        elif ev.event == "pair_removed":
            for cell in ev.cells:
                self.states[cell] = "empty"
                self.settled.discard(cell)
            self.pairs_found = sum(s == "empty" for s in self.states) // 2
        return None

    def sync(self, board: list) -> bool:
        """Reconcile with a board snapshot (``vision/board``); True if the view changed.

        Events can be missed (deliberation restarting, a dropped sample); the snapshot is the
        ground truth for what vision can see: occluded cells are left as they are.
        """
        changed = False
        for i, obs in enumerate(board):
            state = getattr(obs, "state", None)
            if state not in ("face_down", "face_up", "empty") or state == self.states[i]:
                continue
            self.states[i] = state
            if state != "face_up":
                self.settled.discard(i)
            if state == "face_up" and getattr(obs, "face", None):
                self.known[i] = obs.face
                self.flipped = [c for c in self.flipped if c != i] + [i]
            changed = True
        if changed:
            self.pairs_found = sum(s == "empty" for s in self.states) // 2
        return changed

    def cells_of(self, face: str) -> list[int]:
        """Cells where ``face`` has been seen and which are still on the board."""
        return [c for c, f in self.known.items() if f == face and self.states[c] != "empty"]

    def unseen(self) -> list[int]:
        """Face-down cells whose face the robot has never seen."""
        return [i for i, s in enumerate(self.states) if s == "face_down" and i not in self.known]

    def known_pair(self) -> tuple[int, int] | None:
        """Two face-down cells known to match, if any."""
        by_face: dict[str, list[int]] = {}
        for c, f in self.known.items():
            if self.states[c] == "face_down":
                by_face.setdefault(f, []).append(c)
        for cells in by_face.values():
            if len(cells) == 2:
                return cells[0], cells[1]
        return None
