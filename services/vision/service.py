"""The vision service: analyses frames at a fixed rate and publishes board state and card events."""

from __future__ import annotations

import logging

from common import topics
from common.clock import WorldClock
from common.messages.base import Envelope, now_ns
from common.messages.deliberation import GameEvent
from common.messages.vision import BoardState, CardEvent
from common.service import Service, on
from services.vision.config import VisionConfig
from services.vision.detectors import DETECTORS
from services.vision.tracker import BoardTracker

log = logging.getLogger(__name__)


class VisionService(Service):
    """Runs the detector each frame, keeps a multi-frame consensus, publishes stable events."""

    name = "vision"
    config_class = VisionConfig
    outputs = (topics.VISION_BOARD, topics.VISION_EVENTS)

    config: VisionConfig

    def configure(self) -> None:
        """Build the detector and the tracker."""
        self.settings = self.config.vision
        self.clock = WorldClock(self.config.common.time_scale)
        self.detector = DETECTORS.load(self.settings.detector)(self)
        self.tracker = BoardTracker(self.settings.stable_frames, self.settings.min_confidence,
                                    group_frames=self.settings.group_frames)
        self._last_board: list = []
        self._last_board_s = float("-inf")
        self._catching_up = False
        self._event_failure: str | None = None

    def backends(self) -> dict[str, str]:
        """The detector in use (and, for ``sift``, its source, deck and database)."""
        out = {"detector": self.settings.detector}
        if self.settings.detector != "oracle":
            out.update(source=self.settings.source, deck=self.settings.deck,
                       db=getattr(self.detector, "db_path", "") or "")
        return out

    def frame_period_s(self) -> float:
        """Wall seconds between analysed frames: the world frame rate, capped by the detector's wall rate."""
        period = self.clock.wall_delay(1.0 / self.settings.frame_rate_hz)
        cap = getattr(self.detector, "max_wall_fps", None)
        return max(period, 1.0 / cap) if cap else period

    def on_start(self) -> None:
        """Open the detector's source and start the frame clock."""
        start = getattr(self.detector, "start", None)
        if start is not None:
            start()
        period = self.frame_period_s()
        log.info("vision: %.1f analysed frames per wall second (%.2f per world second)", 1 / period,
                 1 / period / self.config.common.time_scale)
        self.every(period, self.frame)

    def on_stop(self) -> None:
        """Release the detector."""
        self.detector.close()

    def status_notes(self) -> list[str]:
        """The detector's problems, if any (no camera, no board in view, unusable database)."""
        notes = getattr(self.detector, "notes", None)
        out = list(notes()) if notes is not None else []
        if self._event_failure is not None:
            out.append(f"{self.counters['events_failed']} card event(s) could not be published "
                       f"(last: {self._event_failure})")
        return out

    @on(topics.DELIB_GAME)
    def game(self, msg: GameEvent, env: Envelope) -> None:
        """A new deal: forget the old board."""
        if msg.event == "started":
            self.tracker.reset()

    def frame(self) -> None:
        """Analyse one frame: observe, update consensus, publish the board and any events.

        A detector that is behind (frames owed to scenes that have already ended) gets its next
        frame at once rather than at the next tick.
        """
        self._analyse_frame()
        if getattr(self.detector, "behind", False) and not self._catching_up:
            self._catching_up = True
            self.call_later(0.0, self._catch_up)

    def _catch_up(self) -> None:
        self._catching_up = False
        self.counters["frames_back_to_back"] += 1
        self.frame()

    def _analyse_frame(self) -> None:
        obs = self.detector.observe()
        if obs is None:
            return
        self.counters["frames"] += 1
        counters = getattr(self.detector, "counters", None)
        if counters is not None and self.counters["frames"] % 10 == 1:
            for k, v in counters().items():
                self.counters[f"detector.{k}"] = v
        events = self.tracker.update(obs)
        self.counters["tracker.inconsistent"] = self.tracker.inconsistent
        t = getattr(self.detector, "frame_ns", None) or now_ns()
        board = self.tracker.snapshot()
        world = self.clock.world_s()
        if board != self._last_board or world - self._last_board_s >= self.settings.board_period_s:
            self._last_board, self._last_board_s = board, world
            conf = min((c.confidence for c in board if c.state != "occluded"), default=0.0)
            self.publish(topics.VISION_BOARD, BoardState(frame_ns=t, cells=board, confidence=conf))
        for ev in events:
            # One event that cannot be sent must not lose the others of the frame.
            try:
                self.publish(
                    topics.VISION_EVENTS,
                    CardEvent(
                        event=ev.event,  # type: ignore[arg-type]
                        cells=list(ev.cells),
                        faces=list(ev.faces),
                        confidence=ev.confidence,
                        board=board,
                        frame_ns=t,
                    ),
                )
            except Exception as exc:  # noqa: BLE001 - counted, logged and in the status notes
                self.counters["events_failed"] += 1
                self._event_failure = f"{ev.event} {list(ev.cells)}: {type(exc).__name__}: {str(exc).splitlines()[0]}"
                log.exception("vision: could not publish %s %s", ev.event, list(ev.cells))
                continue
            self.counters[f"events.{ev.event}"] += 1
