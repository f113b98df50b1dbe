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

An event names at most two cards (a :class:`~common.messages.vision.CardEvent` holds two): a
third card turned back while two are already waiting is reported in an event of its own, and
cards that change in the same frame are paired in order (a removal pairs cards of one face).

After :meth:`reset` (a new deal) every cell is known to hold a face-down card: a card first seen
face up after it was hidden (a hand resting on it when the game started, or the board not yet in
view) is reported flipped up. A card seen face up from the very first look after the reset, and
any card at the first sight of a tracker that was never reset (the service started mid-game),
is taken as the starting position, without an event.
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
    dealt: bool = False  # reset for a new deal: the card is known face down until seen
    hidden: bool = False  # seen occluded since the reset, before any believed state
    up_seq: int = 0  # when it was last believed turned face up (orders the cards of a move)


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

    _up_seq: int = 0

    def reset(self) -> None:
        """Forget everything: a new game is dealt, every card face down (see the module docstring)."""
        self.cells = [_Cell(dealt=True) for _ in range(N_CELLS)]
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
                cell.hidden = cell.hidden or (cell.dealt and cell.believed is None)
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
                old = cell.believed
                if old is None and cell.hidden and key[0] == "face_up":
                    old = ("face_down", None)  # dealt face down, turned up under the hand
                changed.append((i, old, key, cell.candidate_conf))
                if key[0] == "face_up":
                    self._up_seq += 1
                    cell.up_seq = self._up_seq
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
                events += self._emit("cards_flipped_back", back)
            if removed:
                events += self._emit("pair_removed", removed)
        for item in up:
            events.append(self._event("card_flipped_up", [item]))
        if up:
            events += self._matched({i for i, _, _ in up})
        return events

    def _matched(self, just_up: set[int]) -> list[BoardEvent]:
        """``pair_matched`` when the last two cards turned up (one of them just now) show one face.

        The last two, not "the only two face up": a card still believed face up whose removal was
        never seen (glare on the bare mat, a hand left over it) must not hide the next match; a
        third card turned up is not matched with an older one.
        """
        face_up = [i for i, c in enumerate(self.cells) if c.believed and c.believed[0] == "face_up"]
        if len(face_up) < 2:
            return []
        last = sorted(sorted(face_up, key=lambda i: self.cells[i].up_seq)[-2:])
        if not just_up & set(last):
            return []
        a, b = (self.cells[i].believed for i in last)
        if a is None or b is None or a[1] is None or a[1] != b[1]:
            return []
        conf = min(self.cells[i].believed_conf for i in last)
        return [BoardEvent("pair_matched", tuple(last), (a[1], b[1]), conf)]

    def _grouped(self, new: dict[str, list[tuple[int, str | None, float]]], flush_all: bool) -> list[BoardEvent]:
        """Two-card events, held back while the other card of the move is still changing."""
        target = {"cards_flipped_back": "face_down", "pair_removed": "empty"}
        out = []
        for name in ("cards_flipped_back", "pair_removed"):
            fresh = new[name]
            if fresh and len(self._pending.get(name, [])) + len(fresh) > 2:
                # An event names two cards at most: what waited is a move of its own.
                out += self._emit(name, self._pending.pop(name, []))
                self._pending_age.pop(name, None)
            if fresh:
                self._pending.setdefault(name, []).extend(fresh)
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
                out += self._emit(name, items)
                del self._pending[name]
                del self._pending_age[name]
        return out

    def _emit(self, name: str, items: list[tuple[int, str | None, float]]) -> list[BoardEvent]:
        """The events of ``items`` (cards that changed the same way), two cards at most each."""
        out: list[BoardEvent] = []
        for chunk in _pairs(items, by_face=name == "pair_removed"):
            out += self._removal(chunk) if name == "pair_removed" else [self._event(name, chunk)]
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


def _pairs(items: list[tuple[int, str | None, float]], by_face: bool) -> list[list[tuple[int, str | None, float]]]:
    """``items`` in groups of at most two, in order; ``by_face``: cards of one face together first,
    and a card of unknown face (never seen up) with a card whose partner is missing."""
    if len(items) <= 2:
        return [items] if items else []
    if not by_face:
        return [items[k:k + 2] for k in range(0, len(items), 2)]
    groups: list[list[tuple[int, str | None, float]]] = []
    for item in items:
        if item[1] is None:
            continue
        mate = next((g for g in groups if len(g) == 1 and g[0][1] == item[1]), None)
        if mate is not None:
            mate.append(item)
        else:
            groups.append([item])
    for item in items:
        if item[1] is not None:
            continue
        lone = next((g for g in groups if len(g) == 1), None)
        if lone is not None:
            lone.append(item)
        else:
            groups.append([item])
    order = {i: k for k, (i, _, _) in enumerate(items)}
    groups = [sorted(g, key=lambda it: order[it[0]]) for g in groups]
    return sorted(groups, key=lambda g: order[g[0][0]])
