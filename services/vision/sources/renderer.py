"""The ``renderer`` source: a simulated camera filming the simulated world's board.

It watches ``sim/board`` (the true board, with the cells the person's hand is over), files every
board in a :class:`~services.vision.render.timeline.SceneTimeline`, and renders the frame the
timeline asks for: the board at that instant, the hand of the move animating over the moved
cards, and now and then a hand that passes over the board without a move.
"""

from __future__ import annotations

import logging
import random
import time
from collections.abc import Callable

from common import topics
from common.messages.base import Envelope
from common.messages.sim import WorldBoard
from services.vision.analyser import layout_of
from services.vision.render.scene import BoardRenderer, Scene
from services.vision.render.timeline import SceneTimeline, Shot
from services.vision.sources.base import Frame, SourceContext

log = logging.getLogger(__name__)

MOVE_HAND_S = 0.6  # world seconds of the move's hand animation (the simulated world's hand_s)
# Beyond this lag (world seconds) ended scenes are skipped rather than filmed late: only
# reached when the machine cannot keep up at all, since a missed scene can miss an event.
MAX_LAG_S = 20.0


class RendererSource:
    """Rendered frames of the world board (see the module docstring)."""

    def __init__(self, ctx: SourceContext, now: Callable[[], int] = time.time_ns) -> None:
        """Args:
        ctx: The service's context: settings, time scale, seed, deck, and a way to subscribe.
        now: Wall clock in ns (tests drive it).
        """
        if ctx.deck is None:
            raise ValueError("the renderer needs a deck")
        vs = ctx.settings
        rs = vs.renderer
        self.scale = ctx.time_scale
        self.layout = layout_of(vs.board)
        self.renderer = BoardRenderer(ctx.deck, rs, self.layout, seed=ctx.seed * 7919 + rs.seed)
        wall_ns_per_world_s = 1e9 / ctx.time_scale
        grid = (self.layout.margin_mm + 20, self.layout.margin_mm + 20,
                self.layout.size_mm - self.layout.margin_mm - 20, self.layout.size_mm - self.layout.margin_mm - 20)
        gap = 60.0 / rs.passing_hands_per_min if rs.passing_hands_per_min > 0 else 0.0
        self.timeline = SceneTimeline(
            period_ns=int(wall_ns_per_world_s / vs.frame_rate_hz),
            frames_per_scene=rs.frames_per_scene,
            hand_frames=rs.hand_frames,
            max_lag_ns=int(MAX_LAG_S * wall_ns_per_world_s),
            passing_mean_gap_ns=int(gap * wall_ns_per_world_s),
            passing_ns=int(rs.passing_hand_s * wall_ns_per_world_s),
            grid_mm=grid,
            rng=random.Random(ctx.seed * 104729 + rs.seed + 1),
        )
        self._deck_faces = list(ctx.deck.faces)
        self._faces: tuple[int, ...] | None = None
        self._warned_names = False
        self._warned_stamp = False
        self._now = now
        self._n = 0
        self.max_fps: float | None = None
        self.problem: str | None = "no world board seen yet"
        if ctx.subscribe is not None:
            ctx.subscribe(topics.SIM_BOARD, self.on_board)

    def on_board(self, msg: WorldBoard, env: Envelope | None = None) -> None:
        """The world's board changed."""
        if self._faces is not None and tuple(msg.faces) != self._faces:
            self.renderer.deal()  # a new deal: the cards are laid out afresh
        self._faces = tuple(msg.faces)
        now = self._now()
        misstamped = self.timeline.misstamped_boards
        filed = self.timeline.add_board(msg, msg.t_ns, now)
        if self.timeline.misstamped_boards > misstamped and not self._warned_stamp:
            # Once: a clock that is off stays off; detector.misstamped_boards counts the rest.
            off_s, side = abs(now - msg.t_ns) / 1e9, "before" if msg.t_ns < now else "after"
            log.warning("sim/board stamped %.1f s %s this clock (t_ns=%d): filed %.1f s before it instead; are the "
                        "clocks of the sim and vision hosts in step?", off_s, side, msg.t_ns, (now - filed) / 1e9)
            self._warned_stamp = True
        self.problem = None

    def open(self) -> None:
        """Nothing to open: frames come once the world shows its board."""

    def _names(self, b: WorldBoard) -> tuple[str, ...]:
        if all(n in self._deck_faces for n in b.face_names):
            return tuple(b.face_names[f] for f in b.faces)
        if not self._warned_names:
            log.warning("the world's face names %s are not the deck's %s: drawing faces by face id",
                        b.face_names, self._deck_faces)
            self._warned_names = True
        return tuple(self._deck_faces[f] for f in b.faces)

    def scene(self, shot: Shot) -> Scene:
        """What the frame of ``shot`` shows."""
        b = shot.board
        hands = []
        elapsed = (shot.t_ns - shot.board_t_ns) * self.scale / 1e9
        if b.occluded:
            leftmost = min(b.occluded, key=lambda c: c % 4)
            for cell in b.occluded:
                h = self.renderer.hand_over(cell, min(1.0, elapsed / MOVE_HAND_S))
                if len(b.occluded) > 1 and cell == leftmost:
                    h = type(h)(h.x_mm, h.y_mm, -h.angle_deg, h.tone, left=True)
                hands.append(h)
        for p in shot.passing:
            phase = (shot.t_ns - p.start_ns) / max(1, p.end_ns - p.start_ns)
            hands.append(self.renderer.passing_hand(p.target_mm, phase, p.left))
        return Scene(self._names(b), tuple(b.states), tuple(hands))

    @property
    def behind(self) -> bool:
        """Frames are owed to scenes that have ended (the service then analyses them at once)."""
        return self.timeline.behind(self._now())

    def read(self) -> Frame | None:
        """The frame the timeline asks for now, or None before the first board."""
        shot = self.timeline.next_shot(self._now())
        if shot is None:
            return None
        scene = self.scene(shot)
        self._n += 1
        return Frame(self.renderer.frame(scene), shot.t_ns, self._n, truth=scene)

    def close(self) -> None:
        """Nothing to release."""
