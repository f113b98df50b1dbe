"""The physio service's core without the bus: pipeline calls in, the published timeline out.

:class:`PhysioCore` is what the service runs on its loop and what ``replay`` and
``brian physio replay`` run offline, so a recording played either way gives the same
:class:`SampleEntry` / :class:`SensorEntry` timeline, entry for entry. The service only maps
each entry to a bus message (``physio.heart_rate`` / ``physio.sensor_state``) and its time to
the wall clock.
"""

from __future__ import annotations

from dataclasses import asdict, dataclass
from typing import Any, Literal, Protocol, TypeAlias

from services.physio.pipeline import (
    Arousal,
    BaselineMoved,
    BaselineReady,
    HeartRatePipeline,
    HeartRateSample,
    Output,
    SensorLost,
    SensorRecovered,
)
from services.physio.pipeline_config import PipelineConfig

__all__ = ["Entry", "InputKind", "InputSink", "PhysioCore", "SampleEntry", "SensorEntry", "entry_from_dict"]

InputKind: TypeAlias = Literal["reading", "tick", "game_started"]


@dataclass(frozen=True, slots=True)
class SampleEntry:
    """One 2 Hz sample as published on ``physio.heart_rate``.

    Attributes:
        t_ns: Pipeline time of the grid point.
        bpm: Heart rate, None when invalid.
        valid: Whether ``bpm`` is usable.
        reason: Why the sample is invalid.
        arousal: ``"high"``, ``"low"`` or ``"unknown"``.
        delta_bpm: Sample minus baseline, when arousal is known.
        baseline_bpm: The game's baseline at that point, once ready: the one ``delta_bpm`` is
            against (with a tracking baseline, where it was when this sample was judged).
    """

    t_ns: int
    bpm: float | None
    valid: bool
    reason: str | None
    arousal: str
    delta_bpm: float | None
    baseline_bpm: float | None


@dataclass(frozen=True, slots=True)
class SensorEntry:
    """A change of the sensor's state as published on ``physio.sensor_state``.

    Attributes:
        t_ns: Pipeline time of the grid point where it was detected.
        state: ``"baseline_ready"``, ``"lost"`` or ``"recovered"``.
        baseline_bpm: The new baseline, for ``baseline_ready``.
        detail: A human-readable explanation.
    """

    t_ns: int
    state: str
    baseline_bpm: float | None
    detail: str


Entry: TypeAlias = SampleEntry | SensorEntry


def entry_to_dict(entry: Entry) -> dict[str, Any]:
    """An entry as a JSON-ready mapping with a ``type`` key (``"sample"`` or ``"sensor"``)."""
    return {"type": "sample" if isinstance(entry, SampleEntry) else "sensor", **asdict(entry)}


def entry_from_dict(data: dict[str, Any]) -> Entry:
    """The inverse of :func:`entry_to_dict`.

    Raises:
        ValueError: If the mapping is not an entry.
    """
    fields = {k: v for k, v in data.items() if k != "type"}
    try:
        if data.get("type") == "sample":
            return SampleEntry(**fields)
        if data.get("type") == "sensor":
            return SensorEntry(**fields)
    except TypeError as exc:
        raise ValueError(f"not a timeline entry: {exc}") from None
    raise ValueError(f"not a timeline entry: type {data.get('type')!r}")


class InputSink(Protocol):
    """Receives everything a :class:`PhysioCore` is given and emits (a recorder)."""

    def input(self, kind: InputKind, t_ns: int, bpm: object = None, contact: bool | None = None) -> None:
        """One pipeline call."""

    def outputs(self, entries: list[Entry]) -> None:
        """The entries that call produced."""


class PhysioCore:
    """A :class:`HeartRatePipeline` whose outputs are turned into published entries.

    Args:
        config: The pipeline parameters.
        recorder: If given, every call and its entries are passed to it. A tick is passed
            only when it moves the pipeline's time forward (a tick that does not changes
            nothing), so that a recording holds exactly what determines the outputs.
    """

    def __init__(self, config: PipelineConfig, recorder: InputSink | None = None) -> None:
        self.pipeline = HeartRatePipeline(config)
        self.recorder = recorder
        self._baseline: float | None = None

    @property
    def baseline_bpm(self) -> float | None:
        """The current game's baseline, once ready (a tracking one: where it is now)."""
        return self._baseline

    def feed(self, t_ns: int, bpm: object, contact: bool | None) -> list[Entry]:
        """One reading (see :meth:`HeartRatePipeline.feed`)."""
        if self.recorder is not None:
            self.recorder.input("reading", t_ns, bpm, contact)
        return self._done(self._convert(self.pipeline.feed(t_ns, bpm, contact)))  # type: ignore[arg-type]

    def tick(self, t_ns: int) -> list[Entry]:
        """Advance time without a reading (see :meth:`HeartRatePipeline.tick`)."""
        now = self.pipeline.now_ns
        if self.recorder is not None and (now is None or t_ns > now):
            self.recorder.input("tick", t_ns)
        return self._done(self._convert(self.pipeline.tick(t_ns)))

    def start_game(self, t_ns: int) -> list[Entry]:
        """A game starts: a new baseline (see :meth:`HeartRatePipeline.start_game`)."""
        if self.recorder is not None:
            self.recorder.input("game_started", t_ns)
        entries = self._convert(self.pipeline.start_game(t_ns))
        self._baseline = None
        return self._done(entries)

    def _done(self, entries: list[Entry]) -> list[Entry]:
        if self.recorder is not None and entries:
            self.recorder.outputs(entries)
        return entries

    def _convert(self, outputs: list[Output]) -> list[Entry]:
        out: list[Entry] = []
        sample: HeartRateSample | None = None
        later: list[Entry] = []

        def flush(arousal: Arousal | None) -> None:
            nonlocal sample
            if sample is not None:
                out.append(SampleEntry(
                    t_ns=sample.t_ns,
                    bpm=sample.bpm if sample.valid else None,
                    valid=sample.valid,
                    reason=sample.reason,
                    arousal=arousal.level if arousal is not None else "unknown",
                    delta_bpm=arousal.delta_bpm if arousal is not None else None,
                    baseline_bpm=self._baseline,
                ))
                sample = None
            out.extend(later)
            later.clear()

        for o in outputs:
            if isinstance(o, HeartRateSample):
                flush(None)
                sample = o
            elif isinstance(o, Arousal):
                flush(o)
            elif isinstance(o, BaselineMoved):
                self._baseline = o.baseline_bpm  # the next sample's; this one's was judged before
            elif isinstance(o, BaselineReady):
                self._baseline = o.baseline_bpm
                later.append(SensorEntry(o.t_ns, "baseline_ready", o.baseline_bpm, f"mean of {o.n} valid readings"))
            elif isinstance(o, SensorLost):
                flush(None)
                gap = (o.t_ns - o.since_ns) / 1e9
                out.append(SensorEntry(o.t_ns, "lost", None, f"no accepted reading for {gap:.1f} s"))
            elif isinstance(o, SensorRecovered):
                flush(None)
                out.append(SensorEntry(o.t_ns, "recovered", None, "accepted readings again"))
        flush(None)
        return out
