"""The heart-rate signal pipeline: raw readings in, 2 Hz samples, baseline and arousal out.

Pure code: no bus, no threads, no clock. Time is whatever the caller passes as int
nanoseconds, and it only moves forward through :meth:`HeartRatePipeline.feed`,
:meth:`~HeartRatePipeline.tick` and :meth:`~HeartRatePipeline.start_game`.

**Readings.** A reading may come from any source at any rate. Each one is judged in this order
and, if rejected, counted under its reason (:attr:`HeartRatePipeline.counters`):

1. ``out_of_order``: its time is before the latest time the pipeline has seen; ``duplicate``:
   its time equals the previous reading's. Neither changes any state.
2. ``no_contact``: the sensor said ``contact=False`` (``None`` means "not reported").
3. ``no_value`` (None), ``not_numeric`` (str, bool, ...), ``not_finite`` (NaN, inf),
   ``negative``, ``out_of_range`` (outside ``[min_bpm, max_bpm]``, so 0 lands here).
4. ``artefact``: it differs from the last accepted reading by more than
   ``max_jump_bpm_per_s * dt`` (dt at least ``jump_min_dt_s``, 0.5 s: readings that arrive
   together after a host stall were taken at the sensor's pace). The check is skipped when there is no accepted reading or the
   last one is stale, so the first reading after a gap is always accepted. A real change of
   level is accepted anyway once ``jump_confirm_readings`` (default 3) consecutive rejected
   readings agree with each other (each within the jump limit of the one before it); the
   last of them is accepted. Any reading that is not an artefact breaks the run. With the
   defaults at 2 Hz a one-reading spike is dropped and a sustained step shows up at most 1 s
   late (small steps sooner, as the allowed jump grows with the time since the last accepted
   reading).

**The output grid.** Samples are emitted at every multiple of
:attr:`PipelineConfig.period_ns` (500 ms at 2 Hz) from the first time seen onwards: one per
grid point, none skipped (but see long gaps, below), whatever the input rate. A grid point
``g`` is emitted as soon as time reaches ``g``, and it reflects the readings with time
``<= g`` received by then (a reading fed at exactly ``g`` counts, unless time had already been
advanced to ``g``). The value is the **latest accepted reading**, not a mean of the readings in
the slot: that is how the emWave was read at 2 Hz (values repeat when the source is slower), it
does not depend on the source's rate, and a rejected reading cannot leak into a slot mean.

**Long gaps.** A call that moves time on by more than
:data:`~services.physio.pipeline_config.MAX_GAP_S` (an hour: a clock jump or a bad time stamp,
not a pause in a session) walks the grid only until the sensor is reported lost and the latest
reading is stale, and only while more than ``MAX_GAP_S`` of its span lies ahead. Every later
grid point would repeat the same invalid sample, so they are skipped up to the last grid point
at or before the call's time, which is emitted. So no call, however far it moves time, emits
more than about twice ``MAX_GAP_S`` worth of grid points (``stale_after_s`` and
``sensor_lost_after_s`` are at most ``MAX_GAP_S``, so a gap is settled by then).

A sample is invalid:

- with ``no_data`` before any reading arrived;
- with ``stale`` once the latest reading is older than ``stale_after_s``;
- with the reading's own reason when the latest reading was rejected for ``no_contact`` or a
  bad value (the sensor is telling us there is no usable signal now);
- with ``artefact`` when the latest readings were artefacts for longer than
  ``stale_after_s``. Until then the last accepted value is held and the sample stays valid.

With ``smoothing_samples > 1`` a valid sample's value is the mean of the last valid values
(the window restarts after an invalid sample).

**Lag compensation** (off by default). With ``lag_compensation_s`` = tau the rule judges
``delta + tau * slope`` instead of ``delta``, ``slope`` being the least-squares slope (bpm/s) of
the last ``lag_slope_samples`` valid sample values (the window restarts after an invalid
sample); for a first-order lag with time constant tau that is the rise it is heading for. The
published ``delta_bpm`` is always the plain ``value - baseline``.

**Baseline and arousal.** :meth:`~HeartRatePipeline.start_game` starts a new baseline: the
mean of the first ``baseline_samples`` valid samples on grid points after the call. Those
samples and every sample before the baseline is ready carry arousal ``"unknown"``; every later
valid sample is compared with the baseline by ``arousal_rule``. Invalid samples are
``"unknown"`` too.

**Tracking baseline** (``baseline: "tracking"``, the default; ``"fixed"`` is the paper's). The
baseline is taken as above, then follows the person's resting rate, so that a slow drift or a
person settling after sitting down does not decide arousal in a long game. After each valid
sample has been judged against the baseline (its arousal and ``delta_bpm`` are against the
baseline before the update):

1. a sample the arousal rule reads high (as judged, with the lag term, before debounce; with
   ``abs`` that includes a heart far below the baseline), or more than ``baseline_gate_bpm``
   above it (default: the arousal threshold), is not resting and moves nothing;
2. any other sample moves a resting estimate ``r`` by ``(value - r) * (1 - exp(-dt /
   baseline_tau_s))``, ``dt`` the grid period;
3. from ``baseline_track_after_s`` after the baseline was taken (before, it stays as taken,
   while ``r`` already follows), the baseline moves towards ``r`` by at most
   ``baseline_max_rise_bpm_per_min`` up and ``baseline_max_fall_bpm_per_min`` down (per minute
   of such samples); :class:`BaselineMoved` is emitted when it changed.

Invalid samples (rejected readings, dropouts, staleness, a lost sensor) move nothing. So a
response that lifts the heart beyond the gate is never absorbed, however long it lasts; what
can be absorbed is a rise that stays under the gate, at most at the rise limit. A new game
takes a new baseline as in fixed mode.

**Debounce.** With ``arousal_on_samples`` / ``arousal_off_samples`` above 1 the level
changes only after that many consecutive valid samples agree with the new level (high by the
rule, or low); in between the previous level is kept. Invalid samples (arousal ``"unknown"``)
neither count nor break a run. The level starts low when a baseline becomes ready and after
a sensor loss. With both at 1 (the defaults) every sample is judged on its own, as in the
paper.

**Sensor loss.** Checked on the grid: at the first grid point at least
``sensor_lost_after_s`` after the last accepted reading (or after the first time seen, if
none was ever accepted) :class:`SensorLost` is emitted once; at the first grid point after an
accepted reading arrives :class:`SensorRecovered` is emitted once.

**Order of outputs** at one grid point: :class:`SensorLost` or :class:`SensorRecovered` (if
any), :class:`HeartRateSample`, :class:`BaselineReady` (if this sample completed it),
:class:`Arousal`, :class:`BaselineMoved` (tracking only, if this sample moved the baseline).
Every grid point yields exactly one sample and one arousal.
"""

from __future__ import annotations

import math
import numbers
from collections import deque
from dataclasses import dataclass
from enum import StrEnum
from statistics import fmean
from typing import Literal, TypeAlias

from services.physio.pipeline_config import MAX_GAP_S, PipelineConfig

__all__ = [
    "READING_REASONS",
    "Arousal",
    "ArousalLevel",
    "BaselineMoved",
    "BaselineReady",
    "HeartRatePipeline",
    "HeartRateSample",
    "Output",
    "Reason",
    "SensorLost",
    "SensorRecovered",
]

_NS_PER_S = 1_000_000_000

ArousalLevel: TypeAlias = Literal["high", "low", "unknown"]


class Reason(StrEnum):
    """Why a reading was rejected or a sample is invalid (values are the wire strings)."""

    NO_CONTACT = "no_contact"
    NO_VALUE = "no_value"
    NOT_NUMERIC = "not_numeric"
    NOT_FINITE = "not_finite"
    NEGATIVE = "negative"
    OUT_OF_RANGE = "out_of_range"
    ARTEFACT = "artefact"
    OUT_OF_ORDER = "out_of_order"
    DUPLICATE = "duplicate"
    NO_DATA = "no_data"
    """Sample only: no reading has arrived yet."""
    STALE = "stale"
    """Sample only: the latest reading is older than ``stale_after_s``."""
    POOR_SIGNAL = "poor_signal"
    """Sample only: too many recent readings were artefacts (``max_artefact_share``)."""


READING_REASONS: tuple[Reason, ...] = tuple(
    r for r in Reason if r not in (Reason.NO_DATA, Reason.STALE, Reason.POOR_SIGNAL)
)
"""The reasons a single reading can be rejected for; each has a counter."""

# Rejections that mean "the signal is unusable right now", as opposed to an artefact, where
# the underlying heart rate is assumed to still be the last accepted one.
_SIGNAL_INVALID = frozenset(READING_REASONS) - {
    Reason.ARTEFACT,
    Reason.OUT_OF_ORDER,
    Reason.DUPLICATE,
}


@dataclass(frozen=True, slots=True)
class HeartRateSample:
    """One sample of the output grid.

    Attributes:
        t_ns: Grid time in nanoseconds (a multiple of the grid period).
        bpm: Heart rate (smoothed, if configured), or None when the sample is invalid.
        valid: Whether ``bpm`` is usable.
        reason: Why the sample is invalid (a :class:`Reason` value), None when valid.
    """

    t_ns: int
    bpm: float | None
    valid: bool
    reason: str | None


@dataclass(frozen=True, slots=True)
class BaselineReady:
    """The baseline of the current game is complete.

    Attributes:
        t_ns: Grid time of the sample that completed it.
        baseline_bpm: Mean of the baseline samples.
        n: Number of samples averaged.
    """

    t_ns: int
    baseline_bpm: float
    n: int


@dataclass(frozen=True, slots=True)
class BaselineMoved:
    """A tracking baseline moved (``baseline: "tracking"`` only; a fixed one never moves).

    Attributes:
        t_ns: Grid time of the sample that moved it; the next sample is judged against it.
        baseline_bpm: The baseline now.
    """

    t_ns: int
    baseline_bpm: float


@dataclass(frozen=True, slots=True)
class Arousal:
    """The arousal level at one grid point (emitted with every sample).

    Attributes:
        t_ns: Grid time.
        level: ``"high"`` or ``"low"`` by the configured rule; ``"unknown"`` without a
            baseline, while it is being taken, or when the sample is invalid.
        delta_bpm: Sample minus baseline, or None when the level is ``"unknown"``.
    """

    t_ns: int
    level: ArousalLevel
    delta_bpm: float | None


@dataclass(frozen=True, slots=True)
class SensorLost:
    """No reading has been accepted for ``sensor_lost_after_s``.

    Attributes:
        t_ns: Grid time at which the loss was detected.
        since_ns: Time of the last accepted reading, or the first time the pipeline saw if
            none was ever accepted.
    """

    t_ns: int
    since_ns: int


@dataclass(frozen=True, slots=True)
class SensorRecovered:
    """A reading was accepted again after :class:`SensorLost`.

    Attributes:
        t_ns: Grid time of the first sample after the recovery.
    """

    t_ns: int


Output: TypeAlias = HeartRateSample | BaselineReady | BaselineMoved | Arousal | SensorLost | SensorRecovered


class HeartRatePipeline:
    """Turns raw heart-rate readings into 2 Hz samples, a per-game baseline and arousal.

    See the module docstring for the exact rules. All methods return the outputs that became
    due, in time order; none of them blocks or reads a clock.

    Args:
        config: The pipeline parameters; the defaults are the paper's but for the tracking baseline
            (``baseline: "fixed"`` is the paper's).
    """

    def __init__(self, config: PipelineConfig | None = None) -> None:
        self._config = config if config is not None else PipelineConfig()
        cfg = self._config
        self._period_ns = cfg.period_ns
        self._stale_ns = round(cfg.stale_after_s * _NS_PER_S)
        self._lost_ns = round(cfg.sensor_lost_after_s * _NS_PER_S)
        self._max_gap_ns = round(MAX_GAP_S * _NS_PER_S)

        self._started = False
        self._now_ns = 0
        self._start_ns = 0
        self._next_grid_ns = 0

        self._last_reading_ns: int | None = None
        self._last_verdict: Reason | None = None
        self._last_rejection: Reason | None = None
        self._accepted_ns: int | None = None
        self._accepted_bpm = 0.0
        self._artefact_run: list[tuple[int, float]] = []
        self._quality: deque[bool] = deque(maxlen=cfg.quality_readings)  # True: an artefact

        self._window: deque[float] = deque(maxlen=cfg.smoothing_samples)
        self._slope_window: deque[float] = deque(maxlen=cfg.lag_slope_samples)
        self._baseline_values: list[float] | None = None
        self._baseline_bpm: float | None = None
        self._tracking = cfg.baseline == "tracking"
        self._resting_bpm = 0.0
        self._gate_bpm = cfg.tracking_gate_bpm
        self._ready_ns = 0
        self._track_after_ns = round(cfg.baseline_track_after_s * _NS_PER_S)
        period_s = self._period_ns / _NS_PER_S
        self._rest_gain = -math.expm1(-period_s / cfg.baseline_tau_s)
        self._max_rise = cfg.baseline_max_rise_bpm_per_min * period_s / 60.0
        self._max_fall = cfg.baseline_max_fall_bpm_per_min * period_s / 60.0
        self._lost = False
        self._accepted_since_lost = False
        self._high = False
        self._run = 0
        self._counters: dict[str, int] = {"accepted": 0} | {r.value: 0 for r in READING_REASONS}

    @property
    def config(self) -> PipelineConfig:
        """The parameters this pipeline was built with."""
        return self._config

    @property
    def counters(self) -> dict[str, int]:
        """Readings by outcome: ``"accepted"`` and one key per :data:`READING_REASONS` value.

        A copy, safe to publish in a status reply.
        """
        return dict(self._counters)

    @property
    def last_rejection(self) -> Reason | None:
        """Why the most recently fed reading was rejected, or None if it was accepted."""
        return self._last_rejection

    @property
    def baseline_bpm(self) -> float | None:
        """The current game's baseline (in tracking mode, where it is now), or None before it
        is ready."""
        return self._baseline_bpm

    @property
    def now_ns(self) -> int | None:
        """The latest time the pipeline has been advanced to, or None before the first call."""
        return self._now_ns if self._started else None

    @property
    def sensor_lost(self) -> bool:
        """Whether the sensor is currently reported lost."""
        return self._lost

    def feed(self, t_ns: int, bpm: float | None, contact: bool | None = None) -> list[Output]:
        """Take one raw reading and advance time to it.

        Bad readings never raise: they are rejected, counted and reported through
        :attr:`last_rejection`.

        Args:
            t_ns: Time the reading was taken, in nanoseconds.
            bpm: The heart rate as the source reported it (anything; non-numbers are rejected).
            contact: The sensor's skin-contact flag, or None if it does not report one.

        Returns:
            The outputs of every grid point up to and including ``t_ns``.

        Raises:
            TypeError: If ``t_ns`` is not an integer or ``contact`` is not a bool or None.
        """
        t_ns = _as_time(t_ns)
        if contact is not None and not isinstance(contact, bool):
            raise TypeError(f"contact must be a bool or None, got {type(contact).__name__}")
        self._start_clock(t_ns)
        if t_ns < self._now_ns:
            return self._reject_unordered(Reason.OUT_OF_ORDER)
        if t_ns == self._last_reading_ns:
            return self._reject_unordered(Reason.DUPLICATE)

        out = self._advance(t_ns - 1)
        verdict = self._judge(t_ns, bpm, contact)
        self._quality.append(verdict is Reason.ARTEFACT)
        self._last_reading_ns = t_ns
        self._last_verdict = verdict
        self._last_rejection = verdict
        self._counters["accepted" if verdict is None else verdict.value] += 1
        out.extend(self._advance(t_ns))
        return out

    def tick(self, t_ns: int) -> list[Output]:
        """Advance time without a reading, so that staleness and sensor loss can show.

        Args:
            t_ns: The current time in nanoseconds. A time before the latest one seen is
                ignored.

        Returns:
            The outputs of every grid point up to and including ``t_ns``.

        Raises:
            TypeError: If ``t_ns`` is not an integer.
        """
        t_ns = _as_time(t_ns)
        self._start_clock(t_ns)
        return self._advance(t_ns)

    def start_game(self, t_ns: int) -> list[Output]:
        """Start a new game: discard the baseline and take a new one.

        The new baseline averages the first ``baseline_samples`` valid samples on grid points
        after ``t_ns``, or after the latest time seen if ``t_ns`` is earlier than that.

        Args:
            t_ns: Time the game started, in nanoseconds.

        Returns:
            The outputs of the grid points up to and including ``t_ns``, which still belong to
            the previous baseline.

        Raises:
            TypeError: If ``t_ns`` is not an integer.
        """
        t_ns = _as_time(t_ns)
        self._start_clock(t_ns)
        out = self._advance(t_ns)
        self._baseline_bpm = None
        self._baseline_values = []
        return out

    def _start_clock(self, t_ns: int) -> None:
        if not self._started:
            self._started = True
            self._now_ns = t_ns
            self._start_ns = t_ns
            self._next_grid_ns = -(-t_ns // self._period_ns) * self._period_ns

    def _reject_unordered(self, reason: Reason) -> list[Output]:
        self._last_rejection = reason
        self._counters[reason.value] += 1
        return []

    def _advance(self, until_ns: int) -> list[Output]:
        out: list[Output] = []
        while self._next_grid_ns <= until_ns:
            if until_ns - self._next_grid_ns > self._max_gap_ns and self._settled(self._next_grid_ns):
                # Every grid point up to until_ns would repeat the same invalid sample.
                self._next_grid_ns = until_ns - until_ns % self._period_ns
            out.extend(self._emit(self._next_grid_ns))
            self._next_grid_ns += self._period_ns
        self._now_ns = max(self._now_ns, until_ns)
        return out

    def _settled(self, g_ns: int) -> bool:
        """Whether grid point ``g_ns`` and every later one, until the next call, give the same
        invalid sample and nothing else: the sensor is reported lost (and not yet recovered) and
        the latest reading, if any, is stale."""
        if not self._lost or self._accepted_since_lost:
            return False
        return self._last_reading_ns is None or g_ns - self._last_reading_ns > self._stale_ns

    def _judge(self, t_ns: int, bpm: object, contact: bool | None) -> Reason | None:
        value, reason = self._check_value(bpm, contact)
        if reason is not None:
            self._artefact_run.clear()
            return reason
        if not self._is_artefact(t_ns, value):
            self._accept(t_ns, value)
            return None
        run = self._artefact_run
        if run and self._within_jump(run[-1], t_ns, value):
            run.append((t_ns, value))
        else:
            run[:] = [(t_ns, value)]
        if len(run) >= self._config.jump_confirm_readings:
            self._accept(t_ns, value)
            return None
        return Reason.ARTEFACT

    def _check_value(self, bpm: object, contact: bool | None) -> tuple[float, Reason | None]:
        if contact is False:
            return 0.0, Reason.NO_CONTACT
        if bpm is None:
            return 0.0, Reason.NO_VALUE
        if isinstance(bpm, bool) or not isinstance(bpm, numbers.Real):
            return 0.0, Reason.NOT_NUMERIC
        try:
            value = float(bpm)
        except OverflowError:
            return 0.0, Reason.NOT_FINITE
        if not math.isfinite(value):
            return 0.0, Reason.NOT_FINITE
        if value < 0:
            return 0.0, Reason.NEGATIVE
        if not self._config.min_bpm <= value <= self._config.max_bpm:
            return 0.0, Reason.OUT_OF_RANGE
        return value, None

    def _is_artefact(self, t_ns: int, value: float) -> bool:
        if self._config.max_jump_bpm_per_s is None or self._accepted_ns is None:
            return False
        if t_ns - self._accepted_ns > self._stale_ns:
            return False
        return not self._within_jump((self._accepted_ns, self._accepted_bpm), t_ns, value)

    def _within_jump(self, ref: tuple[int, float], t_ns: int, value: float) -> bool:
        limit = self._config.max_jump_bpm_per_s or 0.0
        ref_ns, ref_bpm = ref
        return abs(value - ref_bpm) <= limit * max((t_ns - ref_ns) / _NS_PER_S, self._config.jump_min_dt_s)

    def _accept(self, t_ns: int, value: float) -> None:
        self._accepted_ns = t_ns
        self._accepted_bpm = value
        self._artefact_run.clear()
        if self._lost:
            self._accepted_since_lost = True

    def _emit(self, g_ns: int) -> list[Output]:
        out: list[Output] = []
        if self._lost:
            if self._accepted_since_lost:
                self._lost = False
                out.append(SensorRecovered(g_ns))
        else:
            since = self._accepted_ns if self._accepted_ns is not None else self._start_ns
            if g_ns - since >= self._lost_ns:
                self._lost = True
                self._accepted_since_lost = False
                self._high, self._run = False, 0
                if self._baseline_values:  # a baseline is of one stretch of rest, not two around a gap
                    self._baseline_values.clear()
                out.append(SensorLost(g_ns, since))

        held, reason = self._held_value(g_ns)
        value: float | None = None
        if reason is None:
            self._window.append(held)
            value = fmean(self._window)
            self._slope_window.append(value)
        else:
            self._window.clear()
            self._slope_window.clear()
        reason_text = None if reason is None else reason.value
        out.append(HeartRateSample(g_ns, value, reason is None, reason_text))
        out.extend(self._arousal(g_ns, value))
        return out

    def _held_value(self, g_ns: int) -> tuple[float, Reason | None]:
        if self._last_reading_ns is None:
            return 0.0, Reason.NO_DATA
        if g_ns - self._last_reading_ns > self._stale_ns:
            return 0.0, Reason.STALE
        if self._last_verdict in _SIGNAL_INVALID:
            return 0.0, self._last_verdict
        if self._accepted_ns is None or g_ns - self._accepted_ns > self._stale_ns:
            return 0.0, Reason.ARTEFACT if self._last_verdict is Reason.ARTEFACT else Reason.STALE
        if self.poor_signal:
            return 0.0, Reason.POOR_SIGNAL
        return self._accepted_bpm, None

    @property
    def poor_signal(self) -> bool:
        """Whether more than ``max_artefact_share`` of the recent readings were artefacts."""
        share, q = self._config.max_artefact_share, self._quality
        return share is not None and 2 * len(q) >= q.maxlen and sum(q) > share * len(q)  # type: ignore[operator]

    @property
    def artefact_share(self) -> tuple[int, int]:
        """``(artefacts, readings)`` among the last ``quality_readings`` readings."""
        return sum(self._quality), len(self._quality)

    def _arousal(self, g_ns: int, value: float | None) -> list[Output]:
        if value is None:
            return [Arousal(g_ns, "unknown", None)]
        if self._baseline_values is not None:
            out: list[Output] = []
            self._baseline_values.append(value)
            if len(self._baseline_values) == self._config.baseline_samples:
                self._baseline_bpm = fmean(self._baseline_values)
                self._baseline_values = None
                self._resting_bpm = self._baseline_bpm
                self._ready_ns = g_ns
                self._high, self._run = False, 0
                out.append(BaselineReady(g_ns, self._baseline_bpm, self._config.baseline_samples))
            out.append(Arousal(g_ns, "unknown", None))
            return out
        if self._baseline_bpm is None:
            return [Arousal(g_ns, "unknown", None)]
        delta = value - self._baseline_bpm
        read_high = self._is_high(delta + self._lag_term())
        out = [Arousal(g_ns, "high" if self._debounced(read_high) else "low", delta)]
        if self._tracking:
            out.extend(self._track(g_ns, value, delta, read_high))
        return out

    def _track(self, g_ns: int, value: float, delta: float, read_high: bool) -> list[Output]:
        """Move a tracking baseline by one valid sample (module docstring, "Tracking baseline")."""
        assert self._baseline_bpm is not None
        # What the rule reads high (before debounce: with the lag term, at the threshold with
        # at_or_above, far below with abs) is never rest, whatever the gate.
        if read_high or delta > self._gate_bpm:
            return []
        self._resting_bpm += (value - self._resting_bpm) * self._rest_gain
        if g_ns - self._ready_ns < self._track_after_ns:
            return []
        # The limit acts on the smooth resting estimate, not on each noisy sample: limiting
        # per-sample steps, unequal up and down, would bias the baseline downwards.
        step = min(max(self._resting_bpm - self._baseline_bpm, -self._max_fall), self._max_rise)
        if step == 0.0:
            return []
        self._baseline_bpm += step
        return [BaselineMoved(g_ns, self._baseline_bpm)]

    def _lag_term(self) -> float:
        """``tau * slope`` over the slope window (0 when compensation is off or the window is short)."""
        tau = self._config.lag_compensation_s
        n = len(self._slope_window)
        if tau is None or n < 2:
            return 0.0
        mid = (n - 1) / 2.0
        mean = fmean(self._slope_window)
        num = sum((i - mid) * (v - mean) for i, v in enumerate(self._slope_window))
        den = sum((i - mid) ** 2 for i in range(n))
        return tau * num / den * (1e9 / self._period_ns)

    def _debounced(self, high: bool) -> bool:
        if high == self._high:
            self._run = 0
            return self._high
        self._run += 1
        needed = self._config.arousal_off_samples if self._high else self._config.arousal_on_samples
        if self._run >= needed:
            self._high, self._run = high, 0
        return self._high

    def _is_high(self, delta: float) -> bool:
        threshold = self._config.arousal_threshold_bpm
        rule = self._config.arousal_rule
        if rule == "above":
            return delta > threshold
        if rule == "at_or_above":
            return delta >= threshold
        return abs(delta) > threshold


def _as_time(t_ns: object) -> int:
    if isinstance(t_ns, bool) or not isinstance(t_ns, numbers.Integral):
        raise TypeError(f"t_ns must be an int number of nanoseconds, got {type(t_ns).__name__}")
    return int(t_ns)
