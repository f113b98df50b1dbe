"""Multi-frame consensus over per-frame board observations, and the card events it implies.

A cell's believed state changes only after ``stable_frames`` consecutive frames agree on the
new state; occluded (or low-confidence) frames neither confirm nor break a change, and the cell
keeps its last believed state. Events are derived from believed changes, so each is published
once, and only when stable.

With ``group_frames`` > 0 (6 by default, as in the service's config), a card turned back or
taken away while the other face-up card is still changing (hidden by the hand, or part-way to
the same new state) waits up to that many frames for it, so the two cards of one move make one
event even when a hand hides one of them for a frame. With 0, events are grouped only within a
frame.
"""

from __future__ import annotations

from dataclasses import dataclass, field

from common.game import N_CELLS
from common.messages.vision import CellObservation

CellKey = tuple[str, str | None]  # (state, face) with state in face_down / face_up / empty


@dataclass(frozen=True)
class BoardEvent:
    """A stable change on the board."""

    event: str
    cells: tuple[int, ...]
    faces: tuple[str | None, ...]
    confidence: float


@dataclass
class _Cell:
    believed: CellKey | None = None
    believed_conf: float = 0.0
    candidate: CellKey | None = None
    candidate_count: int = 0
    candidate_conf: float = 1.0
    occluded: bool = False


@dataclass
class BoardTracker:
    """Turns a stream of per-frame observations into a believed board and events."""

    stable_frames: int = 3
    min_confidence: float = 0.5
    group_frames: int = 6
    cells: list[_Cell] = field(default_factory=lambda: [_Cell() for _ in range(N_CELLS)])
    inconsistent: int = 0
    _pending: dict[str, list[tuple[int, str | None, float]]] = field(default_factory=dict)
    _pending_age: dict[str, int] = field(default_factory=dict)

    def reset(self) -> None:
        """Forget everything (a new game is dealt)."""
        self.cells = [_Cell() for _ in range(N_CELLS)]
        self._pending = {}
        self._pending_age = {}

    def update(self, observations: list[CellObservation]) -> list[BoardEvent]:
        """Take one frame's 16 observations; return the events that became stable."""
        if len(observations) != N_CELLS:
            raise ValueError(f"a frame has {N_CELLS} cell observations, got {len(observations)}")
        changed: list[tuple[int, CellKey | None, CellKey, float]] = []
        for i, obs in enumerate(observations):
            cell = self.cells[i]
            if obs.state == "occluded" or obs.confidence < self.min_confidence:
                cell.occluded = True
                continue
            cell.occluded = False
            key: CellKey = (obs.state, obs.face if obs.state == "face_up" else None)
            if key == cell.believed:
                cell.candidate, cell.candidate_count = None, 0
                cell.believed_conf = max(cell.believed_conf, obs.confidence)
                continue
            if key == cell.candidate:
                cell.candidate_count += 1
                cell.candidate_conf = min(cell.candidate_conf, obs.confidence)
            else:
                cell.candidate, cell.candidate_count, cell.candidate_conf = key, 1, obs.confidence
            if cell.candidate_count >= self.stable_frames:
                changed.append((i, cell.believed, key, cell.candidate_conf))
                cell.believed, cell.believed_conf = key, cell.candidate_conf
                cell.candidate, cell.candidate_count = None, 0
        return self._events(changed)

    def _events(self, changed: list[tuple[int, CellKey | None, CellKey, float]]) -> list[BoardEvent]:
        events: list[BoardEvent] = []
        up, back, removed = [], [], []
        for i, old, new, conf in changed:
            if old is None:
                continue  # first sight of a cell: the starting position, not a move
            transition = (old[0], new[0])
            if transition == ("face_down", "face_up"):
                up.append((i, new[1], conf))
            elif transition == ("face_up", "face_down"):
                back.append((i, old[1], conf))
            elif transition == ("face_up", "empty"):
                removed.append((i, old[1], conf))
            elif transition == ("face_down", "empty") and self.group_frames > 0:
                # Turned up and taken away unseen (under the hand, between frames): only a match
                # leaves the board, so this is the other card of a pair removed now or soon.
                removed.append((i, None, conf))
            else:
                self.inconsistent += 1
        if self.group_frames > 0:
            events += self._grouped({"cards_flipped_back": back, "pair_removed": removed}, flush_all=bool(up))
        else:
            if back:
                events.append(self._event("cards_flipped_back", back))
            if removed:
                events.append(self._event("pair_removed", removed))
        for item in up:
            events.append(self._event("card_flipped_up", [item]))
        if up:
            face_up = [i for i, c in enumerate(self.cells) if c.believed and c.believed[0] == "face_up"]
            if len(face_up) == 2:
                a, b = (self.cells[i].believed for i in face_up)
                if a is not None and b is not None and a[1] is not None and a[1] == b[1]:
                    conf = min(self.cells[i].believed_conf for i in face_up)
                    events.append(BoardEvent("pair_matched", tuple(face_up), (a[1], b[1]), conf))
        return events

    def _grouped(self, new: dict[str, list[tuple[int, str | None, float]]], flush_all: bool) -> list[BoardEvent]:
        """Two-card events, held back while the other card of the move is still changing."""
        target = {"cards_flipped_back": "face_down", "pair_removed": "empty"}
        out = []
        for name in ("cards_flipped_back", "pair_removed"):
            if new[name]:
                self._pending.setdefault(name, []).extend(new[name])
            items = self._pending.get(name)
            if not items:
                continue
            age = self._pending_age[name] = self._pending_age.get(name, -1) + 1
            waiting = [i for i, c in enumerate(self.cells)
                       if c.believed is not None and (
                           (c.believed[0] == "face_up"
                            and (c.occluded or (c.candidate is not None and c.candidate[0] == target[name])))
                           # A pair leaves together: a lone removed card waits for a face-down
                           # card under the hand, or on its way to empty (it was turned up unseen).
                           or (name == "pair_removed" and c.believed[0] == "face_down"
                               and (c.occluded or (c.candidate is not None and c.candidate[0] == "empty"))))]
            if flush_all or len(items) >= 2 or not waiting or age >= self.group_frames:
                out += self._removal(items) if name == "pair_removed" else [self._event(name, items)]
                del self._pending[name]
                del self._pending_age[name]
        return out

    def _removal(self, items: list[tuple[int, str | None, float]]) -> list[BoardEvent]:
        """A pair removal; a card of it never seen face up gets its partner's face, and the flip
        and match it must have had are reported first. An unseen card without a partner is
        counted inconsistent."""
        known = [f for _, f, _ in items if f is not None]
        if not known:
            self.inconsistent += len(items)
            return []
        face = known[0]
        out = []
        for i, f, conf in items:
            if f is None:
                out.append(BoardEvent("card_flipped_up", (i,), (face,), conf))
        filled = [(i, f if f is not None else face, conf) for i, f, conf in items]
        if len(filled) != len(known):
            out.append(self._event("pair_matched", filled))
        out.append(self._event("pair_removed", filled))
        return out

    @staticmethod
    def _event(name: str, items: list[tuple[int, str | None, float]]) -> BoardEvent:
        return BoardEvent(
            name,
            tuple(i for i, _, _ in items),
            tuple(f for _, f, _ in items),
            min(c for _, _, c in items),
        )

    def snapshot(self) -> list[CellObservation]:
        """The believed board; hidden cells are reported occluded with their last state's confidence."""
        out = []
        for cell in self.cells:
            if cell.occluded or cell.believed is None:
                out.append(CellObservation(state="occluded", confidence=cell.believed_conf))
            else:
                state, face = cell.believed
                out.append(CellObservation(state=state, face=face, confidence=cell.believed_conf))  # type: ignore[arg-type]
        return out

    def believed(self) -> list[CellKey | None]:
        """The believed (state, face) of every cell, occlusion ignored."""
        return [c.believed for c in self.cells]
