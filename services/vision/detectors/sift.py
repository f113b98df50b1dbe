"""The ``sift`` detector: frames from the configured source through the SIFT pipeline.

A deck or keypoint database that cannot be loaded does not stop the service: the detector
then reports the reason in the service's status notes and observes nothing.
"""

from __future__ import annotations

import logging
import time
from collections import deque

import cv2

from common.messages.vision import CellObservation
from services.vision.analyser import FrameAnalyser, layout_of
from services.vision.board import TopDown
from services.vision.config import VisionConfig
from services.vision.decks import DeckError, resolve_deck
from services.vision.keypoints import DBError, KeypointDB, cached_db
from services.vision.sources import SOURCES
from services.vision.sources.base import FrameSource, SourceContext

log = logging.getLogger(__name__)
_CODE = {"face_down": "d", "face_up": "U", "empty": ".", "occluded": "?"}
_TRUTH = {"face_down": "d", "face_up": "U", "removed": "."}


def _truth(scene: object) -> str:
    if scene is None:
        return "-"
    return "".join(_TRUTH[s] for s in scene.states) + f" hands={len(scene.hands)}"  # type: ignore[attr-defined]


class SiftDetector:
    """Camera (or rendered) frames to cell observations with the real detector."""

    name = "sift"

    def __init__(self, service: object) -> None:
        """Args:
        service: The vision service (its config; the renderer subscribes through it).
        """
        config: VisionConfig = service.config  # type: ignore[attr-defined]
        vs = config.vision
        cv2.setNumThreads(vs.sift.threads)
        self.problem: str | None = None
        self.analyser: FrameAnalyser | None = None
        self.db_path: str = str(vs.db) if vs.db else ""
        deck = None
        try:
            deck = resolve_deck(vs.deck, vs.cache_dir)
        except DeckError as exc:
            self.problem = f"deck unusable: {exc}"
        card_px = TopDown(layout_of(vs.board), vs.board.px_per_mm).card_px
        try:
            if vs.db is not None:
                db = KeypointDB.load(vs.db)
            elif deck is not None:
                db, path = cached_db(deck, card_px, vs.cache_dir)
                self.db_path = str(path)
            else:
                db = None
            if db is not None:
                self.analyser = FrameAnalyser(db, vs.sift, vs.board)
                self.analyser.refresh_frames = max(1, int(vs.board.refresh_s * vs.frame_rate_hz))
                if deck is not None and db.meta.get("deck_digest") not in (None, deck.digest):
                    log.warning("keypoint database %s was built from another deck than %s", self.db_path, vs.deck)
        except (DBError, ValueError) as exc:
            self.problem = f"keypoint database unusable: {exc}"
        if self.problem:
            log.error("vision detector disabled: %s", self.problem)
        ctx = SourceContext(vs, config.common.time_scale, config.common.seed, deck,
                            service.add_handler)  # type: ignore[attr-defined]
        source_cls = SOURCES.load(vs.source)
        self.source: FrameSource | None = None
        try:
            self.source = source_cls(ctx)
        except ValueError as exc:
            self.problem = self.problem or f"frame source {vs.source!r} unusable: {exc}"
        self.max_wall_fps = min(vs.max_fps, (self.source.max_fps if self.source else None) or vs.max_fps)
        self.frame_ns: int | None = None
        self._times_us: deque[int] = deque(maxlen=300)

    def start(self) -> None:
        """Open the frame source."""
        if self.source is not None:
            self.source.open()

    def observe(self) -> list[CellObservation] | None:
        """Analyse the source's next frame; None when there is none (or no usable database)."""
        if self.analyser is None or self.source is None:
            return None
        frame = self.source.read()
        if frame is None:
            return None
        started = time.thread_time_ns()
        obs = self.analyser.analyse(frame.image)
        self._times_us.append((time.thread_time_ns() - started) // 1000)
        self.frame_ns = frame.t_ns
        if log.isEnabledFor(logging.DEBUG):
            log.debug("frame %d t=%d lag=%.0fms %s truth=%s", frame.index, frame.t_ns, (time.time_ns() - frame.t_ns) / 1e6,
                      "".join(_CODE[o.state] for o in obs), _truth(frame.truth))
        return obs

    @property
    def behind(self) -> bool:
        """The source owes frames of the past (the simulated camera catching up with the world)."""
        return bool(getattr(self.source, "behind", False))

    def notes(self) -> list[str]:
        """Why the detector sees nothing, if it does not."""
        out = [p for p in (self.problem, getattr(self.source, "problem", None)) if p]
        if self.analyser is not None:
            out += [p for p in (self.analyser.frame_problem, self.analyser.board_problem) if p]
        return out

    def counters(self) -> dict[str, int]:
        """Work done so far, and the CPU time per analysed frame."""
        c: dict[str, int] = dict(self.analyser.counters) if self.analyser else {}
        if self._times_us:
            ts = sorted(self._times_us)
            c["frame_cpu_us_p50"] = ts[len(ts) // 2]
            c["frame_cpu_us_p95"] = ts[min(len(ts) - 1, int(len(ts) * 0.95))]
        tl = getattr(self.source, "timeline", None)
        if tl is not None:
            c["catch_up_frames"] = tl.catch_up_frames
            c["skipped_scenes"] = tl.skipped_scenes
            c["passing_hands"] = tl.passing_hands
            c["misstamped_boards"] = tl.misstamped_boards
        return c

    def close(self) -> None:
        """Release the source."""
        if self.source is not None:
            self.source.close()

