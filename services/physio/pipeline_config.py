"""Parameters of the heart-rate signal pipeline (:mod:`services.physio.pipeline`)."""

from __future__ import annotations

from typing import Literal

from pydantic import BaseModel, ConfigDict, Field, model_validator

__all__ = ["MAX_GAP_S", "MIN_TRACKING_GATE_BPM", "ArousalRule", "BaselineMode", "PipelineConfig"]

ArousalRule = Literal["above", "at_or_above", "abs"]

BaselineMode = Literal["fixed", "tracking"]
"""``fixed``: the paper's baseline, taken when a game starts and kept for the whole game;
``tracking``: taken the same way, then moved with the person's resting rate
(:mod:`services.physio.pipeline`, "Tracking baseline")."""

MIN_TRACKING_GATE_BPM = 1.0
"""The lowest gate a tracking baseline accepts: resting samples scatter about 1-2 bpm either side
of the resting rate, and a gate much under that takes only the lower side for rest."""

MAX_GAP_S = 3600.0
"""The longest stretch without input, in seconds, that the output grid is walked through point
by point: an hour, far beyond a game session or a pause between games. A longer gap (a clock
jump, a typo in a recording) is treated as a sensor gap: walked only until the sensor is
reported lost, then skipped (:mod:`services.physio.pipeline`). A recording row that far from
both of its neighbours is a bad time (:mod:`services.physio.recording`)."""


class PipelineConfig(BaseModel):
    """How raw heart-rate readings become 2 Hz samples, a baseline and an arousal level.

    The defaults reproduce the paper (2 Hz, a baseline of 10 valid readings, high arousal when
    a reading is more than 5 bpm above it) plus the artefact filter and staleness rules the
    paper leaves open, except that the baseline tracks the resting rate after a game's first
    five minutes (``baseline: "fixed"`` is the paper's, kept for the whole game); those are this
    project's own choices (measured in ``docs/physio.md``).

    Parameters:
        output_rate_hz: Rate of the output grid in Hz. Samples are emitted at integer
            multiples of ``round(1e9 / output_rate_hz)`` ns. The paper samples at 2 Hz.
        min_bpm: Lowest heart rate accepted as physiological (inclusive).
        max_bpm: Highest heart rate accepted as physiological (inclusive; at most 300, the bound of
            the published heart-rate message).
        max_jump_bpm_per_s: Artefact rejection: a reading that differs from the last accepted
            one by more than ``max_jump_bpm_per_s * dt`` (dt in seconds) is rejected as an
            artefact. None turns the filter off (the paper's literal behaviour).
        jump_min_dt_s: The shortest time the jump limit is scaled by: readings closer together
            than this are judged as if this far apart. Readings that pile up in a host stall
            (serial lines in one read, a burst of BLE notifications) arrive stamped a nanosecond
            apart, but were taken at the sensor's pace, which the host cannot see; without a
            floor any change at all between them was an artefact. 0.5 s: no heart-rate sensor
            we support reports faster, so readings at their own pace are judged as before.
        jump_confirm_readings: A level change is accepted anyway once this many consecutive
            artefact-rejected readings agree with each other (each within the jump limit of
            the one before it). The last of them is accepted. Must be at least 2, otherwise
            no reading could ever be rejected.
        stale_after_s: A reading older than this (strictly) is no longer repeated into the
            output grid; the sample becomes invalid with reason ``"stale"``. Also, the jump
            filter only compares with an accepted reading that is not stale. At most
            :data:`MAX_GAP_S`.
        baseline_samples: Number of valid output samples after ``start_game`` whose mean is
            the baseline. The paper uses 10 (5 s at 2 Hz).
        baseline: ``"tracking"`` (the default: it starts as that mean and follows the resting
            heart rate; see the ``baseline_*`` settings below and
            :mod:`services.physio.pipeline`) or ``"fixed"`` (the paper: that mean is the
            baseline for the whole game).
        baseline_tau_s: Tracking: time constant, in seconds, of the resting-rate estimate (an
            exponential mean of the samples taken as resting).
        baseline_gate_bpm: Tracking: a sample more than this above the baseline is not resting
            and does not move it. None (the default) is ``arousal_threshold_bpm``: no sample
            read as high moves it, by any rule: with ``arousal_rule: abs`` a heart far below
            the baseline does not move it either). At most ``arousal_threshold_bpm``, and at
            least :data:`MIN_TRACKING_GATE_BPM` (also the threshold, when this is None).
        baseline_track_after_s: Tracking: the baseline stays as taken for this long (the
            resting estimate already follows), then tracks. In a game's first minutes a drift
            has had little time to build, and what moves the heart is mostly the game.
        baseline_max_rise_bpm_per_min: Tracking: the fastest the baseline may rise.
        baseline_max_fall_bpm_per_min: Tracking: the fastest the baseline may fall. Faster
            than the rise: arousal only raises the heart, so a heart below its baseline is a
            resting rate that fell (the person settling), never a response.
        arousal_threshold_bpm: Threshold on ``bpm - baseline`` for high arousal (paper: 5).
        arousal_rule: How the threshold is applied: ``"above"`` is ``delta > threshold`` (the
            natural reading of the paper), ``"at_or_above"`` is ``delta >= threshold`` and
            ``"abs"`` is ``|delta| > threshold``.
        smoothing_samples: Moving-mean window over consecutive valid output samples; 1 means
            no smoothing. The window restarts after an invalid sample.
        arousal_on_samples: Debounce: arousal turns high only after this many consecutive
            valid samples meet the rule; until then it stays low. 1 (the paper) switches on
            the first such sample.
        arousal_off_samples: Debounce: high arousal turns low again only after this many
            consecutive valid samples fail the rule. 1 (the paper) switches on the first.
        lag_compensation_s: Off (None, the default) or the heart's response time constant tau in
            seconds: arousal is then judged on ``delta + tau * slope``, the slope (bpm/s) being
            the least-squares slope of the last ``lag_slope_samples`` valid samples, which
            estimates the rise a first-order lag is heading for. The published ``delta_bpm``
            stays the plain difference. Measured in ``docs/physio.md``: it did not help.
        lag_slope_samples: Window of that slope, in consecutive valid samples (restarts after an
            invalid one; no compensation until it holds 2).
        sensor_lost_after_s: With no accepted reading for at least this long, the sensor is
            reported lost (checked on the output grid). At most :data:`MAX_GAP_S`.
        max_artefact_share: Signal quality: while more than this share of the last
            ``quality_readings`` readings were rejected as artefacts, samples are invalid with
            reason ``"poor_signal"`` (arousal unknown), however plausible the value held: a
            sensor reading noise still has readings the artefact filter lets through, and an
            arousal judged on them is noise too. None turns the gate off. Ours, not the paper's.
        quality_readings: The readings that share is taken over (judged only once half of
            them have come).
    """

    model_config = ConfigDict(frozen=True, extra="forbid")

    output_rate_hz: float = Field(default=2.0, gt=0.0, le=1000.0)
    min_bpm: float = Field(default=30.0, ge=0.0)
    max_bpm: float = Field(default=220.0, gt=0.0, le=300.0)
    max_jump_bpm_per_s: float | None = Field(default=25.0, gt=0.0)
    jump_min_dt_s: float = Field(default=0.5, gt=0.0, le=60.0)
    jump_confirm_readings: int = Field(default=3, ge=2)
    stale_after_s: float = Field(default=2.0, gt=0.0, le=MAX_GAP_S)
    baseline_samples: int = Field(default=10, ge=1)
    baseline: BaselineMode = "tracking"
    baseline_tau_s: float = Field(default=60.0, gt=0.0, le=MAX_GAP_S)
    baseline_gate_bpm: float | None = Field(default=None, ge=0.0)
    baseline_track_after_s: float = Field(default=300.0, ge=0.0, le=MAX_GAP_S)
    baseline_max_rise_bpm_per_min: float = Field(default=1.0, gt=0.0, le=60.0)
    baseline_max_fall_bpm_per_min: float = Field(default=3.0, gt=0.0, le=60.0)
    arousal_threshold_bpm: float = Field(default=5.0, ge=0.0)
    arousal_rule: ArousalRule = "above"
    smoothing_samples: int = Field(default=1, ge=1)
    arousal_on_samples: int = Field(default=1, ge=1)
    arousal_off_samples: int = Field(default=1, ge=1)
    lag_compensation_s: float | None = Field(default=None, gt=0.0, le=60.0)
    lag_slope_samples: int = Field(default=8, ge=2, le=120)
    sensor_lost_after_s: float = Field(default=5.0, gt=0.0, le=MAX_GAP_S)
    max_artefact_share: float | None = Field(default=0.3, gt=0.0, le=1.0)
    quality_readings: int = Field(default=20, ge=2, le=1000)

    @model_validator(mode="after")
    def _check_range(self) -> PipelineConfig:
        if self.min_bpm >= self.max_bpm:
            raise ValueError(f"min_bpm ({self.min_bpm}) must be below max_bpm ({self.max_bpm})")
        gate = self.baseline_gate_bpm
        if self.baseline == "tracking" and gate is not None and gate > self.arousal_threshold_bpm:
            raise ValueError(
                f"baseline_gate_bpm ({self.baseline_gate_bpm}) must be at most arousal_threshold_bpm "
                f"({self.arousal_threshold_bpm}): a sample read as high would move the baseline"
            )
        effective = self.tracking_gate_bpm
        if self.baseline == "tracking" and effective < MIN_TRACKING_GATE_BPM:
            raise ValueError(
                f"the tracking baseline's gate ({effective:g} bpm: baseline_gate_bpm, or arousal_threshold_bpm "
                f"when it is unset) must be at least {MIN_TRACKING_GATE_BPM:g} bpm: below that only samples at "
                "or under the baseline are taken for rest, so it could only fall (use baseline: fixed)"
            )
        return self

    @property
    def tracking_gate_bpm(self) -> float:
        """The tracking baseline's gate in force: ``baseline_gate_bpm``, or the arousal threshold."""
        return self.arousal_threshold_bpm if self.baseline_gate_bpm is None else self.baseline_gate_bpm

    @property
    def period_ns(self) -> int:
        """Spacing of the output grid in integer nanoseconds (500 000 000 at 2 Hz)."""
        return round(1e9 / self.output_rate_hz)
