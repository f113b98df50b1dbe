"""The physio service: raw heart rate in, 2 Hz heart rate with validity, baseline and arousal out.

The source (``physio.source``) delivers readings on the service loop; :class:`PhysioCore`
runs them through the pipeline and turns its outputs into entries, published as
``physio.heart_rate`` (every grid point) and ``physio.sensor_state`` (baseline ready, sensor
lost, recovered). Bad input never stops the service: what a source cannot parse is counted
as ``source_rejected.<reason>``, what the pipeline rejects as ``reading_rejected.<reason>``,
and both are logged (the first 20 of each reason, then every 1000th).
"""

from __future__ import annotations

import logging
from collections.abc import Callable
from typing import Any

from common import topics
from common.clock import WorldClock
from common.messages.base import Envelope
from common.messages.deliberation import GameEvent
from common.messages.physio import HeartRate, SensorState
from common.service import Service, on
from services.physio.config import PhysioConfig
from services.physio.pipeline import HeartRatePipeline, Reason
from services.physio.pipeline_config import MAX_GAP_S
from services.physio.recording import Recorder, session_path
from services.physio.sources import SOURCES
from services.physio.sources.base import HeartRateSource
from services.physio.timeline import Entry, PhysioCore, SampleEntry

log = logging.getLogger(__name__)

_NS_PER_S = 1_000_000_000
# Rejections that are the sensor's normal behaviour, not garbage: logged at INFO.
_ROUTINE = frozenset({Reason.ARTEFACT, Reason.NO_CONTACT, Reason.NO_VALUE})


_FUTURE_NS = round(MAX_GAP_S * 1e9)
"""A bus-fed reading stamped further than this ahead of this host's clock is refused (``future``)."""


class PhysioService(Service):
    """Runs the heart-rate pipeline on readings from the configured source and publishes it."""

    name = "physio"
    config_class = PhysioConfig
    outputs = (topics.PHYSIO_HEART_RATE, topics.PHYSIO_SENSOR)

    config: PhysioConfig

    def configure(self) -> None:
        """Build the source, the pipeline and the recorder (no device is opened yet)."""
        self.settings = self.config.physio
        self.clock = WorldClock(self.config.common.time_scale)
        self._late_ns = round(self.settings.late_reading_s * _NS_PER_S)
        self.source: HeartRateSource = SOURCES.load(self.settings.source)(self, self.settings)
        self.pipeline_config = self.source.pipeline_config() or self.settings.pipeline
        self.recorder: Recorder | None = None
        if self.settings.record_to is not None:
            self.recorder = Recorder(session_path(self.settings.record_to), self.settings.source, self.pipeline_config)
        self.core = PhysioCore(self.pipeline_config)
        self.sensor_lost = False

    @property
    def pipeline(self) -> HeartRatePipeline:
        """The pipeline in use."""
        return self.core.pipeline

    def backends(self) -> dict[str, str]:
        """The source in use."""
        return {"source": self.settings.source}

    def status_notes(self) -> list[str]:
        """Sensor state, baseline, the source's own state and the recording."""
        notes = [f"sensor {'lost' if self.sensor_lost else 'ok'}"]
        if self.core.pipeline.poor_signal:
            bad, seen = self.core.pipeline.artefact_share
            notes.append(f"poor signal: {bad} of the last {seen} readings were artefacts; arousal is unknown "
                         "until it clears (check the sensor's fit)")
        refused = self.core.pipeline.last_rejection
        if self.sensor_lost and refused is not None:
            # Lost while readings still come: say why they are refused, not only that they are.
            n = self.counters[f"reading_rejected.{refused.value}"]
            hint = (": stamped earlier than readings already taken, so a clock is behind (the sensor's host, "
                    "or this host's stepped back); keep the hosts' clocks in sync (docs/deployment.md)"
                    if refused.value == "out_of_order" else "")
            notes.append(f"readings are coming but refused: {refused.value} ({n} so far){hint}")
        if self.core.baseline_bpm is not None:
            notes.append(f"baseline ready: {self.core.baseline_bpm:.1f} bpm")
        notes += self.source.notes()
        if self.pipeline_config != self.settings.pipeline:
            notes.append("pipeline settings from the recording, not physio.pipeline")
        if self.recorder is not None:
            notes.append(f"recording to {self.recorder.path}: "
                         + (f"stopped ({self.recorder.failed})" if self.recorder.failed else f"{self.recorder.lines} lines"))
        return notes

    def on_start(self) -> None:
        """Open the recording, start the source, and run the output grid without data too."""
        if self.recorder is not None:
            try:
                self.recorder.open()
                self.core.recorder = self.recorder
                log.info("physio: recording to %s", self.recorder.path)
            except OSError as exc:
                self.recorder.failed = f"{type(exc).__name__}: {exc}"
                log.error("physio: cannot record to %s: %s", self.recorder.path, self.recorder.failed)
        if not self.source.drives_clock:
            period = 1.0 / self.pipeline_config.output_rate_hz
            self.every(self.clock.wall_delay(period), lambda: self.tick(self._live_now()))
        self.source.start()
        if self.source.follows_bus_games() and not self.source.drives_clock:
            # A game may be under way (this process restarted during it), and its start is not
            # announced again: take a baseline now rather than read "unknown" until the next
            # game. A game's start takes a new one, as the paper does.
            log.info("physio: taking a baseline now; each game's start takes a new one")
            self._publish(self.core.start_game(self._live_now()))

    def on_stop(self) -> None:
        """Release the source and close the recording."""
        self.source.close()
        if self.recorder is not None:
            self.recorder.close()

    # -- what sources call (the SourceHost interface) ---------------------------------------------
    def world_ns(self, wall_ns: int | None = None) -> int:
        """World nanoseconds at wall time ``wall_ns`` (default now), never negative."""
        return max(0, self.clock.world_ns(wall_ns))

    def feed(self, t_ns: int, bpm: object, contact: bool | None) -> None:
        """One reading from the source, at pipeline time ``t_ns`` (loop thread)."""
        self.counters["readings"] += 1
        ahead_ns = 0 if self.source.drives_clock else t_ns - self.clock.world_ns()
        if ahead_ns > _FUTURE_NS:
            # Taken, it would move the pipeline's clock there, and every reading after it would
            # be out of order until the clock caught up: the sensor lost for the length of the
            # error. A clock that is off by less (another host's) still works, just offset.
            self.counters["reading_rejected"] += 1
            self.counters["reading_rejected.future"] += 1
            self._log_limited("reading.future", logging.WARNING, "physio: rejected reading %r stamped %.0f s "
                              "ahead of this clock (t=%.2f s): future", bpm, ahead_ns / 1e9, t_ns / 1e9, logger=log)
            return
        entries = self.core.feed(t_ns, bpm, contact)
        reason = self.core.pipeline.last_rejection
        if reason is None:
            self.counters["reading.accepted"] += 1
        else:
            self.counters["reading_rejected"] += 1
            self.counters[f"reading_rejected.{reason.value}"] += 1
            level = logging.INFO if reason in _ROUTINE else logging.WARNING
            self._log_limited(f"reading.{reason.value}", level, "physio: rejected reading %r at t=%.2f s: %s",
                              bpm, t_ns / 1e9, reason.value, logger=log)
        self._publish(entries)

    def tick(self, t_ns: int) -> None:
        """Advance the pipeline without a reading (loop thread)."""
        self._publish(self.core.tick(t_ns))

    def start_game(self, t_ns: int) -> None:
        """Start a new baseline at pipeline time ``t_ns`` (loop thread)."""
        log.info("physio: game started, taking a new baseline")
        self._publish(self.core.start_game(t_ns))

    def source_error(self, reason: str, detail: str) -> None:
        """Count and log input the source could not use."""
        self.counters["source_rejected"] += 1
        self.counters[f"source_rejected.{reason}"] += 1
        self._log_limited(f"source.{reason}", logging.WARNING, "physio: %s source rejected input (%s): %s",
                          self.settings.source, reason, detail, logger=log)

    def source_event(self, event: str, detail: str, *, warning: bool = False) -> None:
        """Count and log a change of the device's state."""
        self.counters[f"source.{event}"] += 1
        log.log(logging.WARNING if warning else logging.INFO, "physio: %s %s", event, detail)

    # -- bus -------------------------------------------------------------------------------------
    @on(topics.DELIB_GAME)
    def game(self, msg: GameEvent, env: Envelope) -> None:
        """A game starts: re-take the baseline (unless a replay takes games from its file)."""
        if msg.event != "started":
            return
        if not self.source.follows_bus_games():
            self.counters["games_ignored"] += 1
            log.info("physio: game %s started; the replay uses the recording's own game starts", msg.game_id)
            return
        self.start_game(self._live_now() if not self.source.drives_clock else self.source.now_ns())

    # -- internals -------------------------------------------------------------------------------
    def _live_now(self) -> int:
        # Behind now by the allowance, so that a reading still on its way is not out of order.
        return max(0, self.clock.world_ns() - self._late_ns)

    def _publish(self, entries: list[Entry]) -> None:
        wall: Callable[[int], int] = self.source.to_wall_ns
        for e in entries:
            if isinstance(e, SampleEntry):
                self.publish(topics.PHYSIO_HEART_RATE, HeartRate(
                    t_ns=wall(e.t_ns), bpm=e.bpm, valid=e.valid, reason=e.reason,
                    baseline_bpm=e.baseline_bpm, arousal=e.arousal, delta_bpm=e.delta_bpm,  # type: ignore[arg-type]
                ))
                continue
            if e.state == "lost":
                self.sensor_lost = True
            elif e.state == "recovered":
                self.sensor_lost = False
            log.log(logging.WARNING if e.state == "lost" else logging.INFO, "physio: sensor %s: %s", e.state, e.detail)
            self.publish(topics.PHYSIO_SENSOR, SensorState(
                t_ns=wall(e.t_ns), state=e.state, baseline_bpm=e.baseline_bpm, detail=e.detail,  # type: ignore[arg-type]
            ))
