"""The tracking baseline: it follows a drifting or settling resting rate, never a sustained
response, ignores what is not a valid sample, and leaves the fixed (paper's) baseline as it was.

The hearts here are seeded and synthetic, with what makes a real resting rate hard to follow:
white noise (1 bpm), respiratory arrhythmia (1.5 bpm at 0.25 Hz) and a slow random wander
(Ornstein-Uhlenbeck, 1.5 bpm, 60 s), as the simulated person has; a response follows its rise
with a 2 s time constant.
"""

from __future__ import annotations

import math
import random
from collections.abc import Callable, Iterable
from statistics import fmean

import pydantic
import pytest

from services.physio.pipeline import (
    Arousal,
    BaselineMoved,
    BaselineReady,
    HeartRatePipeline,
    HeartRateSample,
    Output,
)
from services.physio.pipeline_config import PipelineConfig
from services.physio.recording import read_recording
from services.physio.timeline import PhysioCore, SampleEntry

S = 1_000_000_000
TRACKING = PipelineConfig(baseline="tracking")
FIXED = PipelineConfig(baseline="fixed")
SEEDS = range(6)

Episode = tuple[float, float, float]
"""A sustained response: (start, length in minutes, rise in bpm)."""


def heart(seed: int, minutes: float, rest: Callable[[float], float] = lambda t: 72.0,
          episodes: Iterable[Episode] = ()) -> list[tuple[float, float]]:
    """(time s, bpm) at 2 Hz from 0.5 s: ``rest(t)`` plus wander, breathing, noise and responses."""
    rng = random.Random(seed)
    spans = [(60.0 * a, 60.0 * (a + d), rise) for a, d, rise in episodes]
    wander, phase, response = rng.gauss(0.0, 1.5), rng.uniform(0.0, 2 * math.pi), 0.0
    keep, follow = math.exp(-0.5 / 60.0), 1.0 - math.exp(-0.5 / 2.0)
    out = []
    for i in range(round(minutes * 120)):
        t = 0.5 * (i + 1)
        wander = wander * keep + 1.5 * math.sqrt(1.0 - keep * keep) * rng.gauss(0.0, 1.0)
        response += (sum(r for a, b, r in spans if a <= t < b) - response) * follow
        breathing = 1.5 * math.sin(2 * math.pi * 0.25 * t + phase)
        out.append((t, rest(t) + wander + breathing + response + rng.gauss(0.0, 1.0)))
    return out


def play(config: PipelineConfig, readings: Iterable[tuple[float, object]]) -> list[Output]:
    """A game started at 0, then one reading per grid point."""
    pipe = HeartRatePipeline(config)
    out = pipe.start_game(0)
    for t, bpm in readings:
        out += pipe.feed(round(t * S), bpm)  # type: ignore[arg-type]
    return out


def high_share(out: list[Output], from_s: float, to_s: float) -> float:
    """Share of the grid points in [from_s, to_s) whose arousal is high."""
    levels = [a.level for a in out if isinstance(a, Arousal) and from_s * S <= a.t_ns < to_s * S]
    assert levels
    return sum(level == "high" for level in levels) / len(levels)


def baseline_at(out: list[Output], t_s: float) -> float:
    """The baseline in force at ``t_s`` (the last one announced at or before it)."""
    value = None
    for o in out:
        if o.t_ns > t_s * S:
            break
        if isinstance(o, (BaselineReady, BaselineMoved)):
            value = o.baseline_bpm
    assert value is not None
    return value


def mean_over_seeds(f: Callable[[int], float]) -> float:
    return fmean(f(seed) for seed in SEEDS)


# --- drift -------------------------------------------------------------------------------------


def test_a_rising_resting_rate_reads_low_after_20_minutes_with_tracking_and_high_with_the_fixed_baseline() -> None:
    def share(config: PipelineConfig) -> Callable[[int], float]:
        return lambda seed: high_share(play(config, heart(seed, 26, lambda t: 72.0 + 0.3 * t / 60.0)), 20 * 60, 26 * 60)

    assert mean_over_seeds(share(TRACKING)) < 0.05
    assert mean_over_seeds(share(FIXED)) > 0.5, "the fixed baseline reads a 6 bpm drift as arousal"


def test_a_falling_resting_rate_is_followed_so_a_response_after_20_minutes_still_reads_high() -> None:
    def rest(t: float) -> float:
        return 76.0 - 0.3 * t / 60.0

    def shares(config: PipelineConfig) -> Callable[[int], tuple[float, float]]:
        def run(seed: int) -> tuple[float, float]:
            out = play(config, heart(seed, 24, rest, [(21.0, 2.0, 8.0)]))
            return high_share(out, 15 * 60, 21 * 60), high_share(out, 21 * 60, 23 * 60)
        return run

    calm, response = zip(*(shares(TRACKING)(seed) for seed in SEEDS), strict=True)
    assert fmean(calm) < 0.05
    assert fmean(response) > 0.75 and min(response) > 0.5, "+8 bpm is read high for most of its length"
    _, fixed_response = zip(*(shares(FIXED)(seed) for seed in SEEDS), strict=True)
    assert fmean(fixed_response) < 0.2, "against the start's baseline, +8 bpm after a 6 bpm fall is hidden"
    for seed in SEEDS:
        tracked = baseline_at(play(TRACKING, heart(seed, 21, rest)), 20 * 60)
        assert abs(tracked - rest(20 * 60)) < 2.5, "the tracked baseline is near the resting rate"


def test_a_settle_from_82_to_70_bpm_and_a_later_plus_8_response_is_detected() -> None:
    def rest(t: float) -> float:
        return 70.0 + 12.0 * math.exp(-t / 120.0)

    def response_share(config: PipelineConfig) -> float:
        return mean_over_seeds(lambda seed: high_share(play(config, heart(seed, 13, rest, [(10.0, 2.0, 8.0)])),
                                                       10 * 60, 12 * 60))

    assert response_share(TRACKING) > 0.8
    assert response_share(FIXED) < 0.1, "against 82 bpm, a heart at 70 + 8 reads low"


# --- responses are not absorbed ---------------------------------------------------------------


@pytest.mark.parametrize(("minutes", "rise"), [(1.0, 8.0), (3.0, 10.0), (5.0, 15.0), (3.0, 8.0)])
def test_a_sustained_response_reads_high_for_most_of_its_length_and_the_baseline_stays(minutes: float,
                                                                                        rise: float) -> None:
    def run(seed: int) -> tuple[float, float]:
        out = play(TRACKING, heart(seed, 8 + minutes + 2, lambda t: 72.0 + 0.3 * t / 60.0, [(8.0, minutes, rise)]))
        end_s = (8 + minutes) * 60
        return high_share(out, 8 * 60, end_s), baseline_at(out, end_s) - baseline_at(out, 8 * 60)

    shares, moved = zip(*(run(seed) for seed in SEEDS), strict=True)
    assert fmean(shares) > 0.85 and min(shares) > 0.6
    assert max(moved) < 0.5, "the baseline hardly moves while the response lasts"


def test_a_heart_above_the_gate_never_moves_the_baseline_however_long_it_stays() -> None:
    gate = TRACKING.tracking_gate_bpm
    out = play(TRACKING, [(0.5 * (i + 1), 70.0) for i in range(10)]
               + [(5.0 + 0.5 * (i + 1), 70.0 + gate + 0.5) for i in range(2 * 60 * 30)])
    assert not [o for o in out if isinstance(o, BaselineMoved)]
    assert {a.level for a in out if isinstance(a, Arousal) and a.t_ns > 5 * S} == {"high"}


@pytest.mark.parametrize("config", [
    PipelineConfig(arousal_rule="at_or_above"),  # a whole-number reading exactly at the threshold
    PipelineConfig(arousal_rule="abs"),  # a heart far below the baseline
    PipelineConfig(lag_compensation_s=10.0),  # read high on the slope before the level gets there
], ids=["at_or_above", "abs", "lag"])
def test_no_sample_the_rule_reads_high_moves_the_baseline(config: PipelineConfig) -> None:
    """What the arousal rule reads high is never taken for rest, whichever rule and compensation."""
    if config.arousal_rule == "at_or_above":
        level = [70.0 + config.arousal_threshold_bpm] * (2 * 60 * 30)
    elif config.arousal_rule == "abs":
        level = [70.0 - config.arousal_threshold_bpm - 3.0] * (2 * 60 * 30)
    else:  # after the first minutes, a climb to just under the threshold: read high on the way
        level = [70.0 + min(4.5, max(0.0, 0.1 * (i - 2 * 60 * 6))) for i in range(2 * 60 * 30)]
    out = play(config, [(0.5 * (i + 1), 70.0) for i in range(10)]
               + [(5.0 + 0.5 * (i + 1), bpm) for i, bpm in enumerate(level)])
    read_high = [a.t_ns for a in out if isinstance(a, Arousal) and a.level == "high"]
    assert read_high, "the case reads high somewhere (or it tests nothing)"
    moved = {o.t_ns for o in out if isinstance(o, BaselineMoved)}
    assert not moved & set(read_high)
    if config.lag_compensation_s is None:  # the lag case ends at rest 4.5 bpm up, which may be taken
        assert baseline_at(out, 35 * 60) == 70.0  # held high all along: never absorbed


@pytest.mark.parametrize("kwargs", [{"baseline_gate_bpm": 0.0}, {"arousal_threshold_bpm": 0.0},
                                    {"baseline_gate_bpm": 0.5}])
def test_a_gate_that_would_let_only_falls_in_is_refused(kwargs: dict[str, float]) -> None:
    """With a gate at (or about) 0 only samples at or below the baseline feed it: it can only fall."""
    with pytest.raises(pydantic.ValidationError, match="gate"):
        PipelineConfig(baseline="tracking", **kwargs)
    PipelineConfig(baseline="fixed", **kwargs)  # the fixed baseline has no gate


def test_the_baseline_moves_no_faster_than_its_limits() -> None:
    cfg = TRACKING
    period_s = cfg.period_ns / S
    rise, fall = (cfg.baseline_max_rise_bpm_per_min * period_s / 60, cfg.baseline_max_fall_bpm_per_min * period_s / 60)
    # Down 12 bpm at once, then back up 4 bpm (under the gate): both steps are faster than the limits.
    out = play(cfg, [(0.5 * (i + 1), 82.0) for i in range(10)]
               + [(5.0 + 0.5 * (i + 1), 70.0) for i in range(2 * 60 * 10)]
               + [(605.0 + 0.5 * (i + 1), 74.0) for i in range(2 * 60 * 10)])
    values = [82.0] + [o.baseline_bpm for o in out if isinstance(o, BaselineMoved)]
    steps = [b - a for a, b in zip(values, values[1:], strict=False)]
    assert min(steps) >= -fall - 1e-9 and max(steps) <= rise + 1e-9
    assert min(steps) == pytest.approx(-fall) and max(steps) == pytest.approx(rise), "both limits are reached"
    assert baseline_at(out, 605) == pytest.approx(70.0, abs=0.1), "ten minutes are enough to settle 12 bpm"


def test_the_baseline_stays_as_taken_for_the_first_minutes_then_follows_what_the_resting_estimate_learnt() -> None:
    after = TRACKING.baseline_track_after_s
    assert after > 0
    out = play(TRACKING, [(0.5 * (i + 1), 80.0) for i in range(10)]
               + [(5.0 + 0.5 * (i + 1), 74.0) for i in range(round(2 * (after + 300)))])
    moved = [o for o in out if isinstance(o, BaselineMoved)]
    assert moved and moved[0].t_ns >= round((5.0 + after) * S)
    assert baseline_at(out, 5.0 + after - 0.5) == 80.0
    fall = TRACKING.baseline_max_fall_bpm_per_min
    one_step = fall * 0.5 / 60
    assert baseline_at(out, 5.0 + after + 60) == pytest.approx(80.0 - fall, abs=one_step + 1e-9), "then at the limit"
    assert baseline_at(out, 5.0 + after + 300) == pytest.approx(74.0, abs=0.01)


# --- what is not a valid sample moves nothing --------------------------------------------------


def test_invalid_and_out_of_range_readings_and_a_silent_sensor_do_not_move_the_baseline() -> None:
    pipe = HeartRatePipeline(TRACKING)
    out = pipe.start_game(0)
    t = 0.0
    for _ in range(10):
        t += 0.5
        out += pipe.feed(round(t * S), 74.0)
    for _ in range(round(2 * (TRACKING.baseline_track_after_s + 60))):  # it starts moving down towards 68
        t += 0.5
        out += pipe.feed(round(t * S), 68.0)
    before, moved_so_far = pipe.baseline_bpm, len([o for o in out if isinstance(o, BaselineMoved)])
    assert before is not None and moved_so_far > 0 and before < 74.0
    garbage: list[tuple[object, bool | None]] = [(0, None), (250, None), (400.0, None), (float("nan"), None),
                                                 (float("inf"), None), (-5, None), (None, None), ("72", None),
                                                 (True, None), (68.0, False), (29.9, None), (220.1, None)]
    later: list[Output] = []
    for i in range(2 * 60 * 2):
        t += 0.5
        bad, contact = garbage[i % len(garbage)]
        later += pipe.feed(round(t * S), bad, contact)  # type: ignore[arg-type]
    t += 120.0
    later += pipe.tick(round(t * S))  # two minutes without a reading: stale, then lost
    samples = [o for o in later if isinstance(o, HeartRateSample)]
    assert samples and not any(s.valid for s in samples)
    assert not [o for o in later if isinstance(o, BaselineMoved)]
    assert pipe.baseline_bpm == before


# --- fixed mode, games, determinism, the published timeline -----------------------------------


def test_the_fixed_baseline_ignores_the_tracking_settings_and_never_moves() -> None:
    readings = heart(1, 12, lambda t: 72.0 + 0.3 * t / 60.0, [(5.0, 2.0, 10.0)])
    other = PipelineConfig(baseline="fixed", baseline_tau_s=5.0, baseline_gate_bpm=0.0, baseline_track_after_s=0.0,
                           baseline_max_rise_bpm_per_min=50.0, baseline_max_fall_bpm_per_min=50.0)
    out = play(FIXED, readings)
    assert play(other, readings) == out
    assert not [o for o in out if isinstance(o, BaselineMoved)]
    (ready,) = [o for o in out if isinstance(o, BaselineReady)]
    assert ready.baseline_bpm == fmean(bpm for _, bpm in readings[:10])
    assert all(a.delta_bpm == pytest.approx(s.bpm - ready.baseline_bpm)
               for s, a in zip(out, out[1:], strict=False)
               if isinstance(s, HeartRateSample) and isinstance(a, Arousal) and a.delta_bpm is not None)


def test_a_tracking_baseline_is_retaken_when_a_game_starts() -> None:
    pipe = HeartRatePipeline(PipelineConfig(baseline="tracking", max_jump_bpm_per_s=None))
    pipe.start_game(0)
    for t, bpm in heart(2, 10, lambda t: 80.0 - 0.5 * t / 60.0):
        pipe.feed(round(t * S), bpm)
    assert pipe.baseline_bpm is not None and pipe.baseline_bpm < 78.0
    out = pipe.start_game(round(600.2 * S))
    assert pipe.baseline_bpm is None
    for i in range(10):
        out += pipe.feed(round((600.5 + 0.5 * i) * S), 90.0)
    assert [o for o in out if isinstance(o, BaselineReady)] == [BaselineReady(round(605.0 * S), 90.0, 10)]
    assert pipe.baseline_bpm == 90.0


def test_the_tracking_baseline_is_the_same_every_time() -> None:
    readings = heart(3, 15, lambda t: 70.0 + 12.0 * math.exp(-t / 120.0), [(9.0, 2.0, 8.0)])
    first = play(TRACKING, readings)
    assert play(TRACKING, readings) == first
    assert len([o for o in first if isinstance(o, BaselineMoved)]) > 100


def test_each_published_sample_carries_the_baseline_it_was_judged_against() -> None:
    core = PhysioCore(TRACKING)
    core.start_game(0)
    entries = []
    for t, bpm in heart(4, 6, lambda t: 80.0 - 2.0 * t / 60.0):
        entries += core.feed(round(t * S), bpm, None)
    samples = [e for e in entries if isinstance(e, SampleEntry) and e.delta_bpm is not None]
    assert len({e.baseline_bpm for e in samples}) > 100, "the published baseline moves"
    assert all(e.delta_bpm == pytest.approx(e.bpm - e.baseline_bpm) for e in samples)  # type: ignore[operator]
    assert core.baseline_bpm == core.pipeline.baseline_bpm < samples[0].baseline_bpm  # type: ignore[operator]


# --- config ------------------------------------------------------------------------------------


@pytest.mark.parametrize("kwargs", [
    {"baseline": "sliding"},
    {"baseline": "tracking", "baseline_gate_bpm": 5.5},
    {"baseline": "tracking", "baseline_gate_bpm": 3.0, "arousal_threshold_bpm": 2.0},
    {"baseline_tau_s": 0},
    {"baseline_gate_bpm": -1},
    {"baseline_track_after_s": -1},
    {"baseline_max_rise_bpm_per_min": 0},
    {"baseline_max_fall_bpm_per_min": -1},
])
def test_invalid_tracking_settings_are_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(pydantic.ValidationError):
        PipelineConfig(**kwargs)  # type: ignore[arg-type]


def test_a_recording_made_before_the_tracking_baseline_replays_with_the_fixed_one(tmp_path) -> None:
    path = tmp_path / "old.jsonl"
    path.write_text('{"type": "header", "format": "brian.physio.recording", "version": 1, "source": "ble", '
                    '"pipeline": {"baseline_samples": 10, "arousal_threshold_bpm": 5.0}}\n'
                    '{"type": "reading", "t_ns": 1000000000, "bpm": 70, "contact": true}\n', encoding="utf-8")
    rec = read_recording(path)
    assert rec.pipeline is not None and rec.pipeline.baseline == "fixed"


def test_the_default_baseline_tracks_and_the_papers_fixed_one_is_chosen_by_config(monkeypatch) -> None:
    from common.config import load_config
    from services.physio.config import PhysioConfig

    assert PipelineConfig().baseline == "tracking"
    assert load_config(PhysioConfig, "physio", "local").physio.pipeline.baseline == "tracking"
    monkeypatch.setenv("BRIAN_PHYSIO__PIPELINE__BASELINE", "fixed")
    assert load_config(PhysioConfig, "physio", "local").physio.pipeline.baseline == "fixed"
