"""PipelineConfig: the paper's defaults and validation."""

from __future__ import annotations

import pydantic
import pytest

from services.physio.pipeline_config import MAX_GAP_S, PipelineConfig


def test_defaults_reproduce_the_paper() -> None:
    cfg = PipelineConfig()
    assert cfg.output_rate_hz == 2.0
    assert cfg.period_ns == 500_000_000
    assert cfg.baseline_samples == 10
    assert cfg.arousal_threshold_bpm == 5.0
    assert cfg.arousal_rule == "above"
    assert cfg.smoothing_samples == 1


def test_config_is_frozen() -> None:
    with pytest.raises(pydantic.ValidationError):
        PipelineConfig().min_bpm = 10  # type: ignore[misc]


def test_unknown_keys_are_rejected() -> None:
    with pytest.raises(pydantic.ValidationError, match="extra"):
        PipelineConfig(baseline_sample=10)  # type: ignore[call-arg]


@pytest.mark.parametrize(
    "kwargs",
    [
        {"min_bpm": 100, "max_bpm": 100},
        {"min_bpm": 120, "max_bpm": 100},
        {"jump_confirm_readings": 1},
        {"output_rate_hz": 0},
        {"baseline_samples": 0},
        {"smoothing_samples": 0},
        {"stale_after_s": 0},
        {"sensor_lost_after_s": -1},
        {"stale_after_s": MAX_GAP_S + 1},
        {"sensor_lost_after_s": 1e9},
        {"max_jump_bpm_per_s": 0},
        {"arousal_rule": "below"},
    ],
)
def test_invalid_settings_are_rejected(kwargs: dict[str, object]) -> None:
    with pytest.raises(pydantic.ValidationError):
        PipelineConfig(**kwargs)  # type: ignore[arg-type]


def test_the_jump_filter_can_be_turned_off() -> None:
    assert PipelineConfig(max_jump_bpm_per_s=None).max_jump_bpm_per_s is None


def test_the_grid_period_is_rounded_to_whole_nanoseconds() -> None:
    assert PipelineConfig(output_rate_hz=3.0).period_ns == 333_333_333
