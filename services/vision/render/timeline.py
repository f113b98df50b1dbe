"""When the simulated camera takes its frames, and what each one shows.

The world changes in *scenes*: a board state, with or without a hand over it. A camera
running at ``frame_rate_hz`` world frames per second films a scene lasting ``d`` world seconds
about ``d * frame_rate_hz`` times. Under a time scale that rate, in wall time, is more than
this machine can render and analyse (10 Hz at 8x is 80 wall frames per second), so the
service analyses at most ``max_fps`` wall frames per second and the timeline decides what each
of them shows:

* normally the live world (the frame is taken now);
* but when a scene has ended with fewer frames than a real camera would have taken of it (up
  to ``frames_per_scene`` of a still board, ``hand_frames`` of a scene with a hand in it: the
  consensus needs a few clear looks at every state, and a hand only has to be seen), the next
  frames film that scene at its own world instants first:
  the camera is then briefly behind the world, never blind to a short scene. A scene that
  ended more than ``max_lag_s`` world seconds ago is skipped instead, so the lag is bounded.

Frames owed to ended scenes are analysed back to back (see :meth:`SceneTimeline.behind`), so
the ``max_fps`` cap only paces live frames: the machine works hard only while the world moves.
At time scale 1 with ``max_fps`` above the frame rate this is exactly a live camera.

The same bound keeps a bad clock cheap: a board stamped more than ``max_lag_s`` before the
camera's clock is filed at the oldest instant still filmed, one stamped more than that after
it (a clock far off) is filed now, and passing hands are only drawn for that window, so a
board from 1970 or a clock that jumps costs what a lag of ``max_lag_s`` costs.
"""

from __future__ import annotations

import bisect
import random
from collections import Counter
from dataclasses import dataclass, field
from typing import Any


@dataclass(frozen=True)
class PassingHand:
    """A hand that passes over the board without a move.

    Attributes:
        start_ns: When it appears (wall ns).
        end_ns: When it has gone.
        target_mm: The board point it reaches to.
        left: A left hand.
    """

    start_ns: int
    end_ns: int
    target_mm: tuple[float, float]
    left: bool


@dataclass
class Shot:
    """One frame to render: when, and the world at that instant.

    Attributes:
        t_ns: The world instant shown (wall ns).
        board: The world board then (a ``sim.board`` message).
        board_t_ns: When that board began.
        passing: Passing hands over the board then.
        catch_up: The frame films a scene that has already ended.
    """

    t_ns: int
    board: Any
    board_t_ns: int
    passing: list[PassingHand]
    catch_up: bool


@dataclass
class SceneTimeline:
    """The world's scenes and the camera's coverage of them (see the module docstring).

    Attributes:
        period_ns: Wall ns between two frames of a camera at the world frame rate.
        frames_per_scene: Frames a still scene gets at least (if it lasts long enough).
        hand_frames: Frames a scene with a hand over the board gets at least.
        max_lag_ns: Scenes that ended longer ago (wall ns) are not filmed late; boards stamped
            further than this from the clock are filed within it (0: no bound).
        passing_mean_gap_ns: Mean wall ns between passing hands (0: none).
        passing_ns: How long a passing hand stays (wall ns).
        grid_mm: (x0, y0, x1, y1) of the grid, where passing hands reach.
        rng: Seeded; draws the passing hands.
    """

    period_ns: int
    frames_per_scene: int = 4
    hand_frames: int = 2
    max_lag_ns: int = 0
    passing_mean_gap_ns: int = 0
    passing_ns: int = 0
    grid_mm: tuple[float, float, float, float] = (0.0, 0.0, 1.0, 1.0)
    rng: random.Random = field(default_factory=lambda: random.Random(0))
    _bounds: list[int] = field(default_factory=list)
    _board_ts: list[int] = field(default_factory=list)
    _boards: list[Any] = field(default_factory=list)
    _passing: list[PassingHand] = field(default_factory=list)
    _next_passing_ns: int | None = None
    _count: Counter[int] = field(default_factory=Counter)
    _t_last: int | None = None
    skipped_scenes: int = 0
    catch_up_frames: int = 0
    passing_hands: int = 0
    misstamped_boards: int = 0

    def add_board(self, board: Any, t_ns: int, now: int | None = None) -> int:
        """The world showed ``board`` from ``t_ns``; returns the time it is filed under.

        A board that arrives after the camera already filmed that instant starts just after
        the last frame: what was filmed stays filmed. Given the clock ``now``, a board stamped
        more than ``max_lag_ns`` before it is filed at ``now - max_lag_ns`` and one stamped more
        than that after it at ``now``; both count in ``misstamped_boards``.
        """
        t = self._within_lag(t_ns, now)
        if self._t_last is not None:
            t = max(t, self._t_last + 1)
        if self._board_ts:
            t = max(t, self._board_ts[-1] + 1)
        self._boards.append(board)
        self._board_ts.append(t)
        self._add_bound(t)
        if self._next_passing_ns is None and self.passing_mean_gap_ns > 0:
            self._next_passing_ns = t + self._gap()
        return t

    def _within_lag(self, t_ns: int, now: int | None) -> int:
        if now is None or not self.max_lag_ns or abs(t_ns - now) <= self.max_lag_ns:
            return t_ns
        self.misstamped_boards += 1
        return now - self.max_lag_ns if t_ns < now else now

    def _gap(self) -> int:
        return int(self.rng.expovariate(1.0) * self.passing_mean_gap_ns)

    def _add_bound(self, t: int) -> None:
        if not self._bounds or t > self._bounds[-1]:
            self._bounds.append(t)
        elif t not in self._bounds:
            bisect.insort(self._bounds, t)

    def _grow_passing(self, now: int) -> None:
        if self._next_passing_ns is not None and self.max_lag_ns:
            # A hand before the oldest instant still filmed would never be seen; drawing them all
            # after a clock jump would take time and memory in proportion to the jump.
            self._next_passing_ns = max(self._next_passing_ns, now - self.max_lag_ns)
        while self._next_passing_ns is not None and self._next_passing_ns <= now:
            start = max(self._next_passing_ns, (self._t_last or 0) + 1)
            x0, y0, x1, y1 = self.grid_mm
            hand = PassingHand(start, start + self.passing_ns,
                               (self.rng.uniform(x0, x1), self.rng.uniform(y0, y1)), self.rng.random() < 0.5)
            self._passing.append(hand)
            self.passing_hands += 1
            self._add_bound(hand.start_ns)
            self._add_bound(hand.end_ns)
            self._next_passing_ns = hand.end_ns + self._gap()

    def _wanted(self, start: int) -> int:
        b = bisect.bisect_right(self._board_ts, start) - 1
        busy = (b >= 0 and bool(getattr(self._boards[b], "occluded", None))) or any(
            h.start_ns <= start < h.end_ns for h in self._passing)
        return self.hand_frames if busy else self.frames_per_scene

    def behind(self, now: int) -> bool:
        """True when an ended scene still waits for frames: the next frame should come at once."""
        if self._t_last is None or not self._boards:
            return False
        last, live = self._segment(self._t_last), self._segment(now)
        for i in range(max(0, last), live):
            start, end = self._bounds[i], self._bounds[i + 1]
            need = min(self._wanted(start), max(1, (end - start) // self.period_ns))
            if self._count[start] < need and not (self.max_lag_ns and now - end > self.max_lag_ns):
                return True
        return False

    def _segment(self, t: int) -> int:
        return bisect.bisect_right(self._bounds, t) - 1

    def next_shot(self, now: int) -> Shot | None:
        """The frame to take at wall time ``now``, or None (no board yet, or too soon)."""
        if not self._boards:
            return None
        self._grow_passing(now)
        t, catch_up = now, False
        if self._t_last is not None:
            if now - self._t_last < self.period_ns // 2:
                return None
            last, live = self._segment(self._t_last), self._segment(now)
            for i in range(max(0, last), live):
                start, end = self._bounds[i], self._bounds[i + 1]
                need = min(self._wanted(start), max(1, (end - start) // self.period_ns))
                got = self._count[start]
                if got >= need:
                    continue
                if self.max_lag_ns and now - end > self.max_lag_ns:
                    self.skipped_scenes += 1
                    self._count[start] = need
                    continue
                cand = max(start + (2 * got + 1) * (end - start) // (2 * need), self._t_last + 1)
                if cand < end:
                    t, catch_up = cand, True
                    break
        seg = self._segment(t)
        if seg >= 0:
            self._count[self._bounds[seg]] += 1
        self._t_last = t
        self.catch_up_frames += catch_up
        b = bisect.bisect_right(self._board_ts, t) - 1
        if b < 0:
            b = 0
        shot = Shot(t, self._boards[b], self._board_ts[b], [h for h in self._passing if h.start_ns <= t < h.end_ns],
                    catch_up)
        self._prune(t)
        return shot

    def _prune(self, t: int) -> None:
        # Keep the scene the last frame is in and everything after it.
        keep_from = self._segment(t)
        if keep_from > 64:
            cut = keep_from - 1
            old = self._bounds[:cut]
            self._bounds = self._bounds[cut:]
            for s in old:
                self._count.pop(s, None)
            b = bisect.bisect_right(self._board_ts, self._bounds[0]) - 1
            if b > 0:
                self._boards = self._boards[b:]
                self._board_ts = self._board_ts[b:]
            self._passing = [h for h in self._passing if h.end_ns > self._bounds[0]]
