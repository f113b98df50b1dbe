"""The heart-rate pipeline: grid resampling, validity, artefacts, baseline, arousal, sensor loss."""

from __future__ import annotations

import math
import random
from collections.abc import Iterable
from statistics import fmean
from typing import TypeVar

import numpy as np
import pytest

from services.physio.pipeline import (
    READING_REASONS,
    Arousal,
    BaselineReady,
    HeartRatePipeline,
    HeartRateSample,
    Output,
    Reason,
    SensorLost,
    SensorRecovered,
)
from services.physio.pipeline_config import MAX_GAP_S, PipelineConfig

S = 1_000_000_000
HALF = S // 2
NO_JUMP_FILTER = PipelineConfig(max_jump_bpm_per_s=None)

T = TypeVar("T")


def ns(seconds: float) -> int:
    return round(seconds * S)


def of(outputs: Iterable[Output], kind: type[T]) -> list[T]:
    return [o for o in outputs if isinstance(o, kind)]


def sample_at(outputs: Iterable[Output], seconds: float) -> HeartRateSample:
    (sample,) = [s for s in of(outputs, HeartRateSample) if s.t_ns == ns(seconds)]
    return sample


def arousal_at(outputs: Iterable[Output], seconds: float) -> Arousal:
    (arousal,) = [a for a in of(outputs, Arousal) if a.t_ns == ns(seconds)]
    return arousal


def feed_on_grid(
    pipe: HeartRatePipeline, start_s: float, values: Iterable[object], contact: bool | None = None
) -> list[Output]:
    """Feed one reading per grid point (2 Hz) starting at ``start_s``."""
    out: list[Output] = []
    for i, value in enumerate(values):
        out += pipe.feed(ns(start_s + 0.5 * i), value, contact)  # type: ignore[arg-type]
    return out


def with_baseline(config: PipelineConfig, baseline: float = 70.0) -> HeartRatePipeline:
    """A pipeline whose game started at 0 s with a baseline of ``baseline`` (ready at 5.0 s)."""
    pipe = HeartRatePipeline(config)
    pipe.start_game(0)
    out = feed_on_grid(pipe, 0.5, [baseline] * 10)
    assert of(out, BaselineReady) == [BaselineReady(ns(5.0), baseline, 10)]
    return pipe


# --- the 2 Hz grid -----------------------------------------------------------------------------


def test_a_1hz_source_gives_an_exact_2hz_grid_with_each_value_repeated() -> None:
    pipe = HeartRatePipeline()
    out: list[Output] = []
    for k in range(10):
        out += pipe.feed(ns(0.3 + k), 60.0 + k)
    out += pipe.tick(ns(10.0))
    samples = of(out, HeartRateSample)
    assert [s.t_ns for s in samples] == [k * HALF for k in range(1, 21)]
    assert all(s.valid for s in samples)
    assert [s.bpm for s in samples] == [60.0 + math.floor(k * 0.5 - 0.3) for k in range(1, 21)]


def test_a_4hz_source_gives_one_sample_per_slot_holding_the_latest_reading() -> None:
    pipe = HeartRatePipeline()
    readings = [(ns(0.1 + 0.25 * k), 70.0 + (k % 3)) for k in range(40)]
    out: list[Output] = []
    for t, bpm in readings:
        out += pipe.feed(t, bpm)
    samples = of(out, HeartRateSample)
    assert [s.t_ns for s in samples] == [k * HALF for k in range(1, 20)]
    for s in samples:
        latest = max((r for r in readings if r[0] <= s.t_ns), key=lambda r: r[0])
        assert s.bpm == latest[1]


def test_an_irregular_source_still_gives_every_grid_point_exactly_once() -> None:
    rng = random.Random(7)
    pipe = HeartRatePipeline(NO_JUMP_FILTER)
    t, readings, out = ns(0.05), [], []
    while t < ns(60):
        bpm = 70.0 + rng.uniform(-3, 3)
        readings.append((t, bpm))
        out += pipe.feed(t, bpm)
        t += ns(rng.uniform(0.05, 2.5))
    out += pipe.tick(ns(60))
    samples = of(out, HeartRateSample)
    assert [s.t_ns for s in samples] == [k * HALF for k in range(1, 121)]
    for s in samples:
        t_latest, bpm_latest = max((r for r in readings if r[0] <= s.t_ns), key=lambda r: r[0])
        if s.t_ns - t_latest > 2 * S:
            assert (s.valid, s.bpm, s.reason) == (False, None, "stale")
        else:
            assert (s.valid, s.bpm) == (True, bpm_latest)


def test_the_grid_starts_at_the_first_multiple_of_the_period_after_the_first_time_seen() -> None:
    pipe = HeartRatePipeline()
    assert pipe.tick(ns(0.7)) == []
    out = pipe.tick(ns(1.0))
    assert [s.t_ns for s in of(out, HeartRateSample)] == [ns(1.0)]


def test_a_reading_exactly_on_a_grid_point_counts_for_that_point() -> None:
    pipe = HeartRatePipeline()
    out = pipe.feed(ns(1.0), 72.0)
    assert of(out, HeartRateSample) == [HeartRateSample(ns(1.0), 72.0, True, None)]


def test_a_reading_just_after_a_grid_point_waits_for_the_next_one() -> None:
    pipe = HeartRatePipeline()
    pipe.feed(ns(0.9), 72.0)
    out = pipe.feed(ns(1.0) + 1, 74.0)
    assert sample_at(out, 1.0).bpm == 72.0


def test_samples_before_any_reading_are_invalid_with_no_data() -> None:
    pipe = HeartRatePipeline()
    out = pipe.tick(0) + pipe.tick(ns(1.0))
    assert [(s.valid, s.bpm, s.reason) for s in of(out, HeartRateSample)] == [
        (False, None, "no_data")
    ] * 3


def test_a_reading_is_repeated_until_it_is_older_than_stale_after_s() -> None:
    pipe = HeartRatePipeline()
    out = pipe.feed(0, 70.0) + pipe.tick(ns(3.0))
    samples = of(out, HeartRateSample)
    assert [(s.t_ns, s.valid, s.reason) for s in samples] == [
        (0, True, None),
        (ns(0.5), True, None),
        (ns(1.0), True, None),
        (ns(1.5), True, None),
        (ns(2.0), True, None),
        (ns(2.5), False, "stale"),
        (ns(3.0), False, "stale"),
    ]


# --- validity of readings ----------------------------------------------------------------------


def test_contact_false_makes_the_reading_and_its_sample_invalid() -> None:
    pipe = HeartRatePipeline()
    pipe.feed(0, 70.0, contact=True)
    out = pipe.feed(ns(0.5), 70.0, contact=False)
    assert sample_at(out, 0.5) == HeartRateSample(ns(0.5), None, False, "no_contact")
    assert pipe.last_rejection is Reason.NO_CONTACT
    assert pipe.counters["no_contact"] == 1
    assert sample_at(pipe.feed(ns(1.0), 70.0, contact=True), 1.0).valid


def test_contact_none_means_not_reported_and_is_accepted() -> None:
    pipe = HeartRatePipeline()
    assert sample_at(pipe.feed(0, 70.0, contact=None), 0.0).valid
    assert pipe.last_rejection is None


@pytest.mark.parametrize(
    ("bpm", "reason"),
    [
        (29.9, "out_of_range"),
        (220.5, "out_of_range"),
        (0, "out_of_range"),
        (-5.0, "negative"),
        (float("nan"), "not_finite"),
        (float("inf"), "not_finite"),
        (float("-inf"), "not_finite"),
        (10**400, "not_finite"),
        (None, "no_value"),
        ("72", "not_numeric"),
        (True, "not_numeric"),
        ([72], "not_numeric"),
    ],
)
def test_bad_values_are_rejected_with_a_reason_and_counted(bpm: object, reason: str) -> None:
    pipe = HeartRatePipeline()
    pipe.feed(0, 70.0)
    out = pipe.feed(ns(0.5), bpm)  # type: ignore[arg-type]
    assert sample_at(out, 0.5) == HeartRateSample(ns(0.5), None, False, reason)
    assert pipe.last_rejection == reason
    assert pipe.counters[reason] == 1
    assert pipe.counters["accepted"] == 1


@pytest.mark.parametrize("bpm", [30, 30.0, 220, 220.0])
def test_the_physiological_range_is_inclusive(bpm: float) -> None:
    pipe = HeartRatePipeline()
    assert sample_at(pipe.feed(0, bpm), 0.0) == HeartRateSample(0, float(bpm), True, None)


@pytest.mark.parametrize("bpm", [np.float32(72.0), np.float64(72.0), np.int64(72)])
def test_numpy_scalars_are_numbers(bpm: object) -> None:
    pipe = HeartRatePipeline()
    assert sample_at(pipe.feed(0, bpm), 0.0).bpm == 72.0  # type: ignore[arg-type]


# --- artefact rejection ------------------------------------------------------------------------


def test_a_one_reading_spike_of_60_bpm_is_rejected_and_the_old_value_held() -> None:
    pipe = HeartRatePipeline()
    out = feed_on_grid(pipe, 0.0, [70, 70, 70, 70, 130, 70, 70])
    assert [s.bpm for s in of(out, HeartRateSample)] == [70.0] * 7
    assert all(s.valid for s in of(out, HeartRateSample))
    assert pipe.counters["artefact"] == 1
    assert pipe.counters["accepted"] == 6


def test_repeated_isolated_spikes_are_each_rejected() -> None:
    pipe = HeartRatePipeline()
    feed_on_grid(pipe, 0.0, [70, 130, 70, 130, 70, 130, 70])
    assert pipe.counters["artefact"] == 3


def test_a_sustained_step_is_accepted_on_its_third_consistent_reading() -> None:
    pipe = HeartRatePipeline()
    out = feed_on_grid(pipe, 0.0, [70, 70, 70, 70, 110, 110, 110, 110])
    # 110 at 2.0 s and 2.5 s exceed 25 bpm/s * dt from 70 at 1.5 s; the third one confirms.
    assert [s.bpm for s in of(out, HeartRateSample)] == [70.0] * 6 + [110.0] * 2
    assert pipe.counters["artefact"] == 2


def test_the_number_of_confirming_readings_is_configurable() -> None:
    pipe = HeartRatePipeline(PipelineConfig(jump_confirm_readings=4))
    out = feed_on_grid(pipe, 0.0, [70, 70, 70, 70, 130, 130, 130, 130])
    assert [s.bpm for s in of(out, HeartRateSample)] == [70.0] * 7 + [130.0]


def test_artefacts_that_disagree_with_each_other_never_confirm_a_new_level() -> None:
    pipe = HeartRatePipeline()
    out = feed_on_grid(pipe, 0.0, [70, 70, 70, 70])
    for t, bpm in [(2.0, 130), (2.25, 100), (2.5, 130)]:
        out += pipe.feed(ns(t), bpm)
    assert pipe.counters["artefact"] == 3
    assert [(s.bpm, s.valid) for s in of(out, HeartRateSample)][-2:] == [(70.0, True)] * 2
    pipe.feed(ns(2.75), 70)
    assert pipe.last_rejection is None


def test_an_invalid_reading_breaks_a_run_of_confirming_readings() -> None:
    pipe = HeartRatePipeline()
    feed_on_grid(pipe, 0.0, [70, 70, 70, 70, 130, 130])
    pipe.feed(ns(3.0), 130, contact=False)
    out = pipe.feed(ns(3.5), 130)
    assert pipe.last_rejection is Reason.ARTEFACT
    assert sample_at(out, 3.5) == HeartRateSample(ns(3.5), 70.0, True, None)


def test_readings_that_arrive_together_are_judged_as_taken_at_the_sensors_pace() -> None:
    # A host stall piles readings up; the source stamps them 1 ns apart.
    pipe = HeartRatePipeline()
    feed_on_grid(pipe, 0.0, [70, 71, 72])
    t = ns(1.5)
    for k, bpm in enumerate([74, 76, 78]):
        pipe.feed(t + k, bpm)
    assert pipe.counters["artefact"] == 0 and pipe.counters["accepted"] == 6
    for k, bpm in enumerate([140, 78]):  # a spike within a burst is still one
        pipe.feed(t + 10 + k, bpm)
    assert pipe.counters["artefact"] == 1


def test_the_first_reading_after_a_stale_gap_is_accepted_whatever_its_jump() -> None:
    pipe = HeartRatePipeline()
    pipe.feed(0, 70.0)
    # 80 bpm in 2.5 s is beyond 25 bpm/s, but 70 is stale by then, so there is nothing to compare.
    out = pipe.feed(ns(2.5), 150.0)
    assert sample_at(out, 2.5) == HeartRateSample(ns(2.5), 150.0, True, None)


def test_artefacts_outliving_the_held_value_make_the_sample_invalid() -> None:
    pipe = HeartRatePipeline(PipelineConfig(max_jump_bpm_per_s=1.0, jump_confirm_readings=10))
    out = pipe.feed(0, 70.0) + pipe.feed(ns(1.0), 90.0) + pipe.feed(ns(2.0), 90.0)
    out += pipe.tick(ns(2.5))
    assert sample_at(out, 2.0) == HeartRateSample(ns(2.0), 70.0, True, None)
    assert sample_at(out, 2.5) == HeartRateSample(ns(2.5), None, False, "artefact")


def test_without_the_jump_filter_a_spike_is_accepted() -> None:
    pipe = HeartRatePipeline(NO_JUMP_FILTER)
    out = feed_on_grid(pipe, 0.0, [70, 70, 130])
    assert sample_at(out, 1.0).bpm == 130.0
    assert pipe.counters["artefact"] == 0


# --- baseline ----------------------------------------------------------------------------------


def test_the_baseline_is_the_mean_of_the_first_10_valid_samples_after_start_game() -> None:
    pipe = HeartRatePipeline()
    values = [70, 72, 71, 73, 69, 70, 74, 72, 71, 71]  # sum 713
    out = pipe.start_game(0) + feed_on_grid(pipe, 0.5, values + [80])
    assert of(out, BaselineReady) == [BaselineReady(ns(5.0), 71.3, 10)]
    assert pipe.baseline_bpm == 71.3
    assert all(a.level == "unknown" for a in of(out, Arousal) if a.t_ns <= ns(5.0))
    assert arousal_at(out, 5.5) == Arousal(ns(5.5), "high", 80 - 71.3)


def test_invalid_samples_do_not_count_towards_the_baseline() -> None:
    pipe = HeartRatePipeline()
    pipe.start_game(0)
    out: list[Output] = []
    t = 0.5
    valid = [70.0, 71.0, 72.0, 73.0, 74.0, 74.0, 73.0, 72.0, 71.0, 70.0]
    invalid: list[tuple[object, bool | None]] = [
        (0, None),
        (float("nan"), None),
        (250, None),
        (72, False),
    ]
    for i, bpm in enumerate(valid):
        out += pipe.feed(ns(t), bpm)
        t += 0.5
        if i < len(invalid):
            bad, contact = invalid[i]
            out += pipe.feed(ns(t), bad, contact)  # type: ignore[arg-type]
            t += 0.5
    assert of(out, BaselineReady) == [BaselineReady(ns(t - 0.5), fmean(valid), 10)]


def test_samples_before_start_game_do_not_count_towards_the_baseline() -> None:
    pipe = HeartRatePipeline(NO_JUMP_FILTER)
    out = feed_on_grid(pipe, 0.0, [90] * 20)
    out += pipe.start_game(ns(9.5))
    assert of(out, BaselineReady) == []
    out = feed_on_grid(pipe, 10.0, [70] * 10)
    assert of(out, BaselineReady) == [BaselineReady(ns(14.5), 70.0, 10)]


def test_start_game_returns_the_grid_points_due_before_it() -> None:
    pipe = HeartRatePipeline()
    pipe.feed(0, 70.0)
    out = pipe.start_game(ns(1.2))
    assert [s.t_ns for s in of(out, HeartRateSample)] == [ns(0.5), ns(1.0)]


def test_the_baseline_is_retaken_for_every_game() -> None:
    pipe = with_baseline(NO_JUMP_FILTER, 70.0)
    out = feed_on_grid(pipe, 5.5, [80])
    assert arousal_at(out, 5.5).level == "high"
    out = pipe.start_game(ns(5.5)) + feed_on_grid(pipe, 6.0, [80] * 11)
    assert pipe.baseline_bpm == 80.0
    assert of(out, BaselineReady) == [BaselineReady(ns(10.5), 80.0, 10)]
    assert all(a.level == "unknown" for a in of(out, Arousal) if a.t_ns <= ns(10.5))
    assert arousal_at(out, 11.0) == Arousal(ns(11.0), "low", 0.0)


def test_without_a_game_arousal_is_unknown() -> None:
    pipe = HeartRatePipeline()
    out = feed_on_grid(pipe, 0.0, [70] * 30)
    assert {a.level for a in of(out, Arousal)} == {"unknown"}
    assert {a.delta_bpm for a in of(out, Arousal)} == {None}
    assert pipe.baseline_bpm is None


# --- arousal -----------------------------------------------------------------------------------


@pytest.mark.parametrize(
    ("rule", "bpm", "level"),
    [
        ("above", 75.0, "low"),
        ("above", 75.5, "high"),
        ("above", 60.0, "low"),
        ("at_or_above", 75.0, "high"),
        ("at_or_above", 74.5, "low"),
        ("abs", 75.0, "low"),
        ("abs", 75.5, "high"),
        ("abs", 65.0, "low"),
        ("abs", 64.5, "high"),
    ],
)
def test_arousal_rule_and_its_boundary_at_exactly_plus_threshold(
    rule: str, bpm: float, level: str
) -> None:
    pipe = with_baseline(PipelineConfig(arousal_rule=rule))  # type: ignore[arg-type]
    out = pipe.feed(ns(5.5), bpm)
    assert arousal_at(out, 5.5) == Arousal(ns(5.5), level, bpm - 70.0)  # type: ignore[arg-type]


def test_an_invalid_sample_has_unknown_arousal_even_with_a_baseline() -> None:
    pipe = with_baseline(PipelineConfig())
    out = pipe.feed(ns(5.5), 80.0, contact=False)
    assert arousal_at(out, 5.5) == Arousal(ns(5.5), "unknown", None)


def test_a_stress_step_at_1hz_with_noise_raises_arousal_only_after_the_step() -> None:
    rng = random.Random(3)
    pipe = HeartRatePipeline()
    out = pipe.start_game(0)
    for k in range(60):
        level = 72.0 if k < 30 else 88.0
        out += pipe.feed(ns(0.2 + k), round(level + rng.uniform(-1.0, 1.0)))
    levels = [(a.t_ns, a.level) for a in of(out, Arousal)]
    assert all(level in ("unknown", "low") for t, level in levels if t < ns(30.2))
    assert all(level == "high" for t, level in levels if t >= ns(32.5))


# --- smoothing ---------------------------------------------------------------------------------


def test_smoothing_averages_the_last_valid_samples_and_restarts_after_an_invalid_one() -> None:
    pipe = HeartRatePipeline(PipelineConfig(smoothing_samples=3))
    out = feed_on_grid(pipe, 0.0, [70, 73, 76, 79])
    out += pipe.feed(ns(2.0), 79, contact=False)
    out += feed_on_grid(pipe, 2.5, [80, 82])
    assert [s.bpm for s in of(out, HeartRateSample)] == [70.0, 71.5, 73.0, 76.0, None, 80.0, 81.0]


# --- lag compensation (off by default) ---------------------------------------------------------


def _first_high_s(out: list[Output]) -> float:
    return min(a.t_ns for a in of(out, Arousal) if a.level == "high") / S


def test_lag_compensation_judges_the_rise_a_first_order_lag_is_heading_for() -> None:
    assert PipelineConfig().lag_compensation_s is None
    tau = 2.0
    rise = [70.0 + 8.0 * (1 - math.exp(-0.5 * (i + 1) / tau)) for i in range(12)]  # +8 bpm, tau 2 s
    plain, comp = HeartRatePipeline(), HeartRatePipeline(PipelineConfig(lag_compensation_s=tau, lag_slope_samples=4))
    outs = []
    for pipe in (plain, comp):
        out = pipe.start_game(0) + feed_on_grid(pipe, 0.5, [70.0] * 10 + rise)
        assert pipe.baseline_bpm == 70.0
        outs.append(out)
    assert _first_high_s(outs[1]) < _first_high_s(outs[0])
    # The published difference is the plain one; only the judgement is compensated.
    assert [a.delta_bpm for a in of(outs[0], Arousal)] == [a.delta_bpm for a in of(outs[1], Arousal)]


def test_lag_compensation_adds_tau_times_the_least_squares_slope_and_restarts_after_a_gap() -> None:
    cfg = PipelineConfig(lag_compensation_s=2.0, lag_slope_samples=4, arousal_threshold_bpm=4.9)
    pipe = HeartRatePipeline(cfg)
    out = pipe.start_game(0) + feed_on_grid(pipe, 0.5, [70.0] * 10)
    # A ramp of 1 bpm/s: 3 bpm above the baseline plus 2 s x 1 bpm/s = 5 > 4.9, but 3 alone is not.
    out = feed_on_grid(pipe, 5.5, [71.5, 72.0, 72.5, 73.0])
    assert arousal_at(out, 7.0).level == "high"  # window 71.5..73.0: slope exactly 1 bpm/s
    assert arousal_at(out, 7.0).delta_bpm == 3.0
    out = pipe.feed(ns(7.5), 73.0, contact=False) + feed_on_grid(pipe, 8.0, [73.0])
    assert arousal_at(out, 8.0).level == "low", "one sample after a gap: no slope yet, judged on 3 bpm"


# --- sensor loss -------------------------------------------------------------------------------


def test_the_sensor_is_lost_after_sensor_lost_after_s_and_recovers_once() -> None:
    pipe = HeartRatePipeline()
    out = pipe.feed(0, 70.0) + pipe.tick(ns(10.0))
    assert of(out, SensorLost) == [SensorLost(ns(5.0), 0)]
    assert pipe.sensor_lost
    assert pipe.feed(ns(10.2), 70.0) == []
    out = feed_on_grid(pipe, 10.5, [70.0] * 10)
    assert of(out, SensorRecovered) == [SensorRecovered(ns(10.5))]
    assert of(out, SensorLost) == []
    assert not pipe.sensor_lost


def test_the_sensor_is_lost_again_after_a_second_silence() -> None:
    pipe = HeartRatePipeline()
    out = pipe.feed(0, 70.0) + pipe.tick(ns(6.0)) + pipe.feed(ns(6.2), 70.0)
    out += pipe.tick(ns(20.0))
    assert of(out, SensorLost) == [SensorLost(ns(5.0), 0), SensorLost(ns(11.5), ns(6.2))]
    assert of(out, SensorRecovered) == [SensorRecovered(ns(6.5))]


def test_only_invalid_readings_count_as_no_data_for_sensor_loss() -> None:
    pipe = HeartRatePipeline()
    out = pipe.feed(0, 70.0)
    out += feed_on_grid(pipe, 0.5, [70.0] * 12, contact=False)
    assert of(out, SensorLost) == [SensorLost(ns(5.0), 0)]


def test_a_sensor_that_never_sends_is_lost_counting_from_the_first_time_seen() -> None:
    pipe = HeartRatePipeline()
    out = pipe.tick(ns(0.2)) + pipe.tick(ns(8.0))
    assert of(out, SensorLost) == [SensorLost(ns(5.5), ns(0.2))]


def test_outputs_of_one_grid_point_come_in_a_fixed_order() -> None:
    pipe = HeartRatePipeline(PipelineConfig(baseline_samples=1))
    pipe.tick(0)
    pipe.tick(ns(6.0))
    pipe.start_game(ns(6.0))
    out = pipe.feed(ns(6.5), 70.0)
    assert [type(o) for o in out] == [SensorRecovered, HeartRateSample, BaselineReady, Arousal]


# --- time order --------------------------------------------------------------------------------


def test_an_out_of_order_reading_is_rejected_counted_and_changes_nothing() -> None:
    pipe = HeartRatePipeline()
    pipe.feed(ns(1.0), 70.0)
    assert pipe.feed(ns(0.6), 90.0) == []
    assert pipe.last_rejection is Reason.OUT_OF_ORDER
    assert pipe.counters["out_of_order"] == 1
    out = pipe.tick(ns(1.5))
    assert sample_at(out, 1.5).bpm == 70.0


def test_a_reading_older_than_a_tick_is_out_of_order() -> None:
    pipe = HeartRatePipeline()
    pipe.tick(ns(2.0))
    pipe.feed(ns(1.9), 70.0)
    assert pipe.counters["out_of_order"] == 1


def test_a_second_reading_with_the_same_time_is_a_duplicate() -> None:
    pipe = HeartRatePipeline()
    pipe.feed(ns(0.4), 70.0)
    assert pipe.feed(ns(0.4), 71.0) == []
    assert pipe.last_rejection is Reason.DUPLICATE
    assert pipe.counters["duplicate"] == 1
    assert sample_at(pipe.tick(ns(0.5)), 0.5).bpm == 70.0


def test_a_reading_at_the_time_of_a_tick_is_accepted() -> None:
    pipe = HeartRatePipeline()
    pipe.tick(ns(0.4))
    pipe.feed(ns(0.4), 70.0)
    assert pipe.last_rejection is None


def test_a_tick_back_in_time_emits_nothing() -> None:
    pipe = HeartRatePipeline()
    pipe.tick(ns(3.0))
    assert pipe.tick(ns(1.0)) == []
    assert [s.t_ns for s in of(pipe.tick(ns(3.5)), HeartRateSample)] == [ns(3.5)]


def test_a_gap_longer_than_the_longest_is_walked_only_until_the_sensor_is_lost() -> None:
    pipe = HeartRatePipeline()
    out = feed_on_grid(pipe, 0.0, [70.0] * 4)
    out += pipe.feed(ns(1e6), 71.0)
    grid = [s.t_ns for s in of(out, HeartRateSample)]
    assert of(out, SensorLost) == [SensorLost(ns(6.5), ns(1.5))]
    assert grid[:14] == [ns(0.5 * i) for i in range(14)], "walked until the sensor is lost and the reading stale"
    assert grid[14:] == [ns(1e6 - 0.5), ns(1e6)], "then straight to the grid point before the reading"
    assert sample_at(out, 1e6 - 0.5).reason == "stale"
    assert sample_at(out, 1e6).valid and of(out, SensorRecovered) == [SensorRecovered(ns(1e6))]


@pytest.mark.parametrize("seconds", [1e9, 1.7e9, 9e9])
def test_a_tick_far_ahead_takes_no_longer_than_the_longest_gap(seconds: float) -> None:
    pipe = HeartRatePipeline()
    out = pipe.feed(0, 70.0) + pipe.tick(ns(seconds))
    assert len(of(out, HeartRateSample)) < 20
    assert of(out, HeartRateSample)[-1] == HeartRateSample(ns(seconds), None, False, "stale")
    assert pipe.now_ns == ns(seconds)


def test_a_gap_up_to_the_longest_is_walked_grid_point_by_grid_point() -> None:
    pipe = HeartRatePipeline()
    out = pipe.feed(0, 70.0) + pipe.feed(ns(MAX_GAP_S), 70.0)
    assert [s.t_ns for s in of(out, HeartRateSample)] == [ns(0.5 * i) for i in range(round(MAX_GAP_S * 2) + 1)]


def test_counters_list_every_reason_from_the_start() -> None:
    assert HeartRatePipeline().counters == {"accepted": 0} | {r.value: 0 for r in READING_REASONS}
    assert "stale" not in HeartRatePipeline().counters


def test_counters_are_a_copy() -> None:
    pipe = HeartRatePipeline()
    pipe.counters["accepted"] = 99
    assert pipe.counters["accepted"] == 0


@pytest.mark.parametrize("t", [1.0, "0", True, None])
def test_a_non_integer_time_is_a_type_error(t: object) -> None:
    with pytest.raises(TypeError, match="t_ns"):
        HeartRatePipeline().feed(t, 70.0)  # type: ignore[arg-type]


def test_numpy_integer_times_are_accepted() -> None:
    out = HeartRatePipeline().feed(np.int64(ns(1.0)), 70.0)  # type: ignore[arg-type]
    assert sample_at(out, 1.0).t_ns == ns(1.0)


def test_a_non_bool_contact_is_a_type_error() -> None:
    with pytest.raises(TypeError, match="contact"):
        HeartRatePipeline().feed(0, 70.0, contact=1)  # type: ignore[arg-type]


def test_a_baseline_interrupted_by_a_lost_sensor_is_taken_afresh_when_it_is_back() -> None:
    pipe = HeartRatePipeline(NO_JUMP_FILTER)
    pipe.start_game(0)
    out = feed_on_grid(pipe, 0.5, [70.0, 70.0])  # two samples of rest, then the strap slips off
    out += feed_on_grid(pipe, 1800.0, [90.0] * 12)  # half an hour later, at another level
    assert of(out, SensorLost) and of(out, SensorRecovered)
    (ready,) = of(out, BaselineReady)
    assert ready.baseline_bpm == 90.0  # not (2 x 70 + 8 x 90) / 10 = 86


def test_a_sensor_reading_noise_gives_unknown_arousal_not_a_confident_one() -> None:
    rng = random.Random(7)
    pipe = with_baseline(PipelineConfig())
    out = feed_on_grid(pipe, 5.5, [rng.uniform(40, 200) for _ in range(600)])
    levels = [a.level for a in of(out, Arousal)][40:]  # once the gate has the readings it needs
    assert levels.count("unknown") / len(levels) > 0.95
    assert {s.reason for s in of(out, HeartRateSample)[40:]} <= {"poor_signal", "artefact", "stale"}


def test_isolated_spikes_in_a_good_signal_do_not_trip_the_quality_gate() -> None:
    pipe = with_baseline(PipelineConfig())
    values = [70.0 if i % 12 else 140.0 for i in range(200)]  # one spike in 12 readings: 8 %
    out = feed_on_grid(pipe, 5.5, values)
    assert "poor_signal" not in {s.reason for s in of(out, HeartRateSample)}
    assert not pipe.poor_signal and pipe.artefact_share[0] >= 1


def test_the_quality_gate_lets_a_signal_that_recovers_through_again() -> None:
    rng = random.Random(3)
    pipe = with_baseline(PipelineConfig())
    feed_on_grid(pipe, 5.5, [rng.uniform(40, 200) for _ in range(100)])
    assert pipe.poor_signal
    out = feed_on_grid(pipe, 60.0, [72.0] * 40)
    assert not pipe.poor_signal
    assert sample_at(out, 60.0 + 0.5 * 39).valid


def test_without_the_quality_gate_noise_is_judged_as_the_paper_would() -> None:
    rng = random.Random(7)
    pipe = with_baseline(PipelineConfig(max_artefact_share=None))
    out = feed_on_grid(pipe, 5.5, [rng.uniform(40, 200) for _ in range(200)])
    assert "poor_signal" not in {s.reason for s in of(out, HeartRateSample)}
