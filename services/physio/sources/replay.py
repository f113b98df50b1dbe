"""The ``replay`` source: a recording played back through the real pipeline, reproducibly.

Replay runs in the recording's own time. The pipeline is given each recorded call
(reading, tick, game start) with its recorded time stamp, in file order, and the source
itself advances the 2 Hz grid between them (:func:`replay_steps`); the wall clock only decides
*when* each step is played (``replay.speed`` under ``common.time_scale``), never what it
produces. So the published timeline is a function of the file alone: the same at any speed,
on any machine, and, for a recording the service wrote with ``record_to``, the same as the
timeline the recorded run published (:func:`replay_offline` computes it without a bus).
"""

from __future__ import annotations

import time
from collections.abc import Iterator
from dataclasses import dataclass
from typing import TYPE_CHECKING, Any

from common.config import ConfigError
from services.physio.pipeline_config import MAX_GAP_S, PipelineConfig
from services.physio.recording import Item, Recording, read_recording
from services.physio.sources.base import HeartRateSource, SourceHost
from services.physio.timeline import Entry, PhysioCore

if TYPE_CHECKING:
    from services.physio.config import PhysioSettings, ReplaySettings

__all__ = ["ReplaySource", "Step", "plan_items", "replay_offline", "replay_steps"]

_NS_PER_S = 1_000_000_000


@dataclass(frozen=True, slots=True)
class Step:
    """What is played at one grid point.

    Attributes:
        t_ns: The grid point (recording time).
        items: Recorded calls due by then that have not been played, in file order.
        tick: Whether to advance the pipeline to ``t_ns`` afterwards (False before the
            first call, so the pipeline's clock starts where the recording does, and before
            a gap of over :data:`~services.physio.pipeline_config.MAX_GAP_S`, which the next
            call crosses itself).
    """

    t_ns: int
    items: tuple[Item, ...]
    tick: bool


def plan_items(recording: Recording, games: str = "recording") -> list[Item]:
    """The calls to play: the recording's, without game starts if games come from the bus,
    and with one game start at the first row if the recording has none (so a baseline is
    taken).
    """
    items = list(recording.items)
    if games != "recording":
        return [i for i in items if i.kind != "game_started"]
    if not any(i.kind == "game_started" for i in items):
        items.insert(0, Item("game_started", items[0].t_ns, line=0))
    return items


def replay_steps(items: list[Item], period_ns: int, tail_ns: int) -> Iterator[Step]:
    """The steps that play ``items`` on the grid, then ``tail_ns`` beyond the last one.

    At each grid point ``g`` every not yet played item up to the first one later than ``g``
    (in file order) is played, then the pipeline is ticked to ``g``. Every later call is at a
    time after ``g``, so the tick only lets samples out sooner; it never changes one. The
    outputs are exactly those of playing the items alone, plus the tail.

    When the next call is more than ``MAX_GAP_S`` after ``g``, the steps jump to it without a
    tick: the call crosses the gap itself, skipping what the pipeline skips in a long gap
    (:mod:`services.physio.pipeline`), so no gap costs more steps than ``MAX_GAP_S`` allows.
    """
    if not items:
        return
    max_gap_ns = round(MAX_GAP_S * _NS_PER_S)
    g = -(-items[0].t_ns // period_ns) * period_ns
    end = max(i.t_ns for i in items) + tail_ns
    i, n = 0, len(items)
    started = False
    while True:
        first = i
        while i < n and items[i].t_ns <= g:
            i += 1
        started = started or i > first
        far = i < n and items[i].t_ns - g > max_gap_ns
        yield Step(g, tuple(items[first:i]), started and not far)
        if i >= n and g >= end:
            return
        g = -(-items[i].t_ns // period_ns) * period_ns if far else g + period_ns


def play(core: PhysioCore, item: Item) -> list[Entry]:
    """Give one recorded call to ``core``."""
    if item.kind == "reading":
        return core.feed(item.t_ns, item.bpm, item.contact)
    if item.kind == "tick":
        return core.tick(item.t_ns)
    return core.start_game(item.t_ns)


def replay_offline(
    recording: Recording,
    config: PipelineConfig | None = None,
    *,
    games: str = "recording",
    tail_s: float = 10.0,
) -> list[Entry]:
    """The timeline a ``replay`` of ``recording`` publishes, computed without a bus.

    Args:
        recording: The session to play.
        config: Pipeline settings; default: the recording's own, else ``PipelineConfig()`` (the
            tracking baseline; a recording whose pipeline header predates it replays as fixed).
        games: As ``replay.games``.
        tail_s: As ``replay.tail_s``.
    """
    cfg = config or recording.pipeline or PipelineConfig()
    core = PhysioCore(cfg)
    out: list[Entry] = []
    for step in replay_steps(plan_items(recording, games), cfg.period_ns, round(tail_s * _NS_PER_S)):
        for item in step.items:
            out += play(core, item)
        if step.tick:
            out += core.tick(step.t_ns)
    return out


class ReplaySource(HeartRateSource):
    """Plays a recording file as the heart-rate source (``physio.replay``).

    The file is read when the service is configured, so a missing or unreadable file fails
    there; rows that cannot be used are reported as source errors (``replay.<reason>``) when
    playback starts, and the rest plays. Events: ``replay.started``, ``replay.finished``.

    Args:
        host: The physio service.
        settings: The physio section of the config (``settings.replay`` is used).

    Raises:
        ConfigError: Without ``replay.path``, or for a file that is not a usable recording.
    """

    name = "replay"
    drives_clock = True

    def __init__(self, host: SourceHost, settings: PhysioSettings) -> None:
        super().__init__(host, settings)
        self._cfg: ReplaySettings = settings.replay
        if self._cfg.path is None:
            raise ConfigError("source 'replay' needs physio.replay.path (BRIAN_PHYSIO__REPLAY__PATH)")
        self.recording = read_recording(self._cfg.path, self._cfg.format)
        self._pipeline = (self.recording.pipeline if self._cfg.pipeline == "recording" else None) or settings.pipeline
        self._items = plan_items(self.recording, self._cfg.games)
        self._t0 = self._items[0].t_ns
        self._pos = self._t0
        self._origin_wall = 0
        self._steps: Iterator[Step] | None = None
        self._next: Step | None = None
        self._timer: Any = None
        self._closed = False
        self.played = 0
        self.finished = False

    def pipeline_config(self) -> PipelineConfig:
        """The recording's own pipeline settings (``replay.pipeline: recording``), else the config's."""
        return self._pipeline

    def follows_bus_games(self) -> bool:
        """Only with ``replay.games: bus``."""
        return self._cfg.games == "bus"

    def now_ns(self) -> int:
        """The playback position (recording time)."""
        return self._pos

    def to_wall_ns(self, t_ns: int) -> int:
        """When recording time ``t_ns`` is (or was) played, on the wall clock."""
        scale = self._cfg.speed * self.host.clock.time_scale
        return self._origin_wall + round((t_ns - self._t0) / scale)

    def notes(self) -> list[str]:
        """Progress through the file."""
        state = "finished" if self.finished else "playing"
        return [f"replay: {self._cfg.path}: {state}, {self.played}/{len(self._items)} calls, "
                f"{len(self.recording.errors)} unusable rows"]

    def start(self) -> None:
        """Report unusable rows, then start playing after ``replay.start_delay_s``."""
        for err in self.recording.errors:
            self.host.source_error(err.reason, f"{self._cfg.path}:{err.line}: {err.message}")
        self._origin_wall = time.time_ns() + round(self._cfg.start_delay_s * 1e9)
        self._steps = replay_steps(self._items, self._pipeline.period_ns, round(self._cfg.tail_s * _NS_PER_S))
        self._next = next(self._steps, None)
        rows = sum(1 for i in self._items if i.kind == "reading")
        self.host.source_event("replay.started", f"{self._cfg.path}: {rows} readings at speed {self._cfg.speed:g}")
        self._timer = self.host.call_later(self._cfg.start_delay_s, self._pump)

    def close(self) -> None:
        """Stop playing."""
        self._closed = True
        if self._timer is not None:
            self._timer.cancel()

    def _pump(self) -> None:
        """Play every step that is due, then wait for the next one."""
        self._timer = None
        if self._closed:
            return
        now = time.time_ns()
        while self._next is not None and self.to_wall_ns(self._next.t_ns) <= now:
            step = self._next
            for item in step.items:
                self._play(item)
            if step.tick:
                self.host.tick(step.t_ns)
            self._pos = step.t_ns
            self._next = next(self._steps, None) if self._steps is not None else None
        if self._next is None:
            self.finished = True
            self.host.source_event("replay.finished", f"{self._cfg.path}: {self.played} calls played")
            return
        delay = (self.to_wall_ns(self._next.t_ns) - now) / 1e9
        self._timer = self.host.call_later(max(0.0, delay), self._pump)

    def _play(self, item: Item) -> None:
        self.played += 1
        self._pos = max(self._pos, item.t_ns)
        if item.kind == "reading":
            self.host.feed(item.t_ns, item.bpm, item.contact)
        elif item.kind == "tick":
            self.host.tick(item.t_ns)
        else:
            self.host.start_game(item.t_ns)
