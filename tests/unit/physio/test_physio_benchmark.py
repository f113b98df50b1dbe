"""The physio benchmark measures what it says: its scoring on a hand-made game, and determinism."""

from __future__ import annotations

import pytest

from benchmarks.physio import VARIANTS, Game, Point, play_game, score
from common.sim import load_profile


def game(rows: str) -> Game:
    """One row per 0.5 s grid point: truth initial (E/P/N/S), arousal (h/l/u), matched (y/n)."""
    states = {"E": "excited", "P": "pleased", "N": "neutral", "S": "stressed"}
    levels = {"h": "high", "l": "low", "u": "unknown"}
    g = Game("hand", 0)
    for i, row in enumerate(rows.split()):
        truth, level, matched = row
        g.points.append(Point(0.5 * i, states[truth], levels[level], False, matched == "y", "neutral"))
    return g


def test_the_scores_of_a_hand_made_game() -> None:
    # calm, a false high, calm; stress detected after 1 s; calm; excitement already high at its onset.
    g = game("Nln Nhn Nln Sln Sln Shn Shn Nln Nln Nhy Ehy Ehy Ply")
    r = score([g])
    assert r["arousal_accuracy"] == pytest.approx(9 / 13)
    assert r["spells"] == 2 and r["spells_already_high_at_onset"] == 0.5
    assert r["detection_delay_s_p50"] == 1.0 and r["hit_rate"] == 1.0
    assert r["false_high_per_min"] == pytest.approx(2 / (7 * 0.5 / 60))
    acc = r["user_state_accuracy"]
    assert (acc["neutral"], acc["stressed"], acc["excited"], acc["pleased"]) == \
        (pytest.approx(4 / 6), 0.5, 1.0, 1.0)


def test_a_missed_spell_counts_against_the_hit_rate_and_unknown_reads_as_low() -> None:
    r = score([game("Nln Suy Suy Nln")])
    assert r["hit_rate"] == 0.0 and r["stressed_missed"] == 1.0
    assert r["user_state_accuracy"]["stressed"] == 0.0, "unknown arousal fuses as low: neutral, not stressed"


def test_a_benchmark_game_is_the_same_every_time() -> None:
    profile = load_profile("default")
    a, b = play_game(profile, 7, VARIANTS[1]), play_game(profile, 7, VARIANTS[1])
    assert a.points == b.points and a.outcomes == b.outcomes and a.rounds >= 8


def test_the_confusion_matrix_and_the_moments_after_an_outcome() -> None:
    g = game("Nln Nhn Sln Shn Shn Shn Shn Nln")
    g.outcome_times = [1.0]
    g.points[1].cause = "threshold"
    g.points[2].cause = "lag"
    r = score([g])
    assert r["confusion"]["stressed"] == {"excited": 0, "pleased": 0, "neutral": 1, "stressed": 4}
    assert r["confusion"]["neutral"]["stressed"] == 1
    assert r["error_causes"]["stressed"]["lag"] == pytest.approx(1 / 5)
    assert r["error_causes"]["neutral"]["threshold"] == pytest.approx(1 / 3)
    # 2 s after the outcome at 1.0 s is the point at 3.0 s: stressed and read high.
    assert r["after_outcome_accuracy"]["stressed"] == 1.0


def test_every_wrong_grid_point_of_a_game_has_a_cause() -> None:
    g = play_game(load_profile("default"), 3, VARIANTS[1])
    wrong = [p for p in g.points if (p.arousal == "high") != (p.truth in ("excited", "stressed"))]
    assert wrong and all(p.cause in ("threshold", "lag", "physiology", "sensor") for p in wrong)
    assert all(p.cause == "" for p in g.points if p not in wrong)


def test_the_stand_in_robot_reacts_to_rounds_by_deliberations_settle_rule() -> None:
    from benchmarks.physio import SETTLE_S, Variant
    from services.deliberation.config import DeliberationSettings
    from services.physio.pipeline_config import PipelineConfig

    assert SETTLE_S == DeliberationSettings().outcome_settle_s > 0
    profile = load_profile("default")
    held = play_game(profile, 7, Variant("held", PipelineConfig()))
    at_once = play_game(profile, 7, Variant("at_once", PipelineConfig(), settle_s=0.0))
    assert set(at_once.reaction_how) == {"at_once"} and max(at_once.reaction_latency_s) == 0.0
    assert held.reactions and 0.0 < max(held.reaction_latency_s) <= SETTLE_S + 1e-9
    assert set(held.reaction_how) <= {"heart_responded", "settled", "person_acted", "sensor_lost", "dropped_game_over"}
    # Every round gets a reaction, except a last pair the closing line answers.
    assert len(held.reactions) + held.reaction_how["dropped_game_over"] == held.rounds


def test_the_rows_measured_before_the_tracking_baseline_still_read_with_the_fixed_one() -> None:
    from benchmarks.physio import DEFAULT_VARIANT, SWEEP_VARIANTS
    from services.physio.pipeline_config import PipelineConfig

    assert PipelineConfig().baseline == "tracking"
    assert DEFAULT_VARIANT.pipeline.baseline == "fixed", "the fitted model's training games are unchanged"
    for v in VARIANTS + SWEEP_VARIANTS:
        assert v.pipeline.baseline == ("tracking" if v.name.endswith("_tracking") else "fixed"), v.name


def test_a_slow_players_game_is_long_and_a_settling_heart_is_added_to_every_reading() -> None:
    from benchmarks.physio import LONG_SLOW_PLAY, Variant, _settle_bpm
    from services.physio.pipeline_config import PipelineConfig

    assert _settle_bpm(None, 10.0) == 0.0 and _settle_bpm((12.0, 120.0), 0.0) == 12.0
    assert _settle_bpm((12.0, 120.0), 120.0) == pytest.approx(12.0 / 2.718281828, rel=1e-6)
    v = Variant("long", PipelineConfig(baseline="fixed"), slow_play=LONG_SLOW_PLAY, hr_settle=(12.0, 120.0))
    g = play_game(load_profile("default"), 5, v)
    assert g.duration_s > 15 * 60 and g == play_game(load_profile("default"), 5, v)
    # Against the start's baseline the settled heart reads low all game: nothing is read high after 10 min.
    assert not [p for p in g.points if p.t > 600 and p.arousal == "high"]


def test_scripted_sessions_score_each_response_and_the_fixed_baseline_misses_them_after_a_settle() -> None:
    from benchmarks.physio import BASELINE_MODES, EPISODES_MIN, run_sessions

    r = run_sessions(["default"], 2, BASELINE_MODES)
    assert set(r) == {f"{s}_{m}" for s in ("flat", "drift_up", "drift_down", "settle") for m in ("fixed", "tracking")}
    assert len(r["flat_fixed"]["episode_high_each"]) == len(EPISODES_MIN)
    assert r["settle_fixed"]["episode_high"] < 0.3 < 0.8 < r["settle_tracking"]["episode_high"]
    assert r["drift_up_fixed"]["calm_high"] > 0.2 > r["drift_up_tracking"]["calm_high"]
    assert r["flat_fixed"]["absorbed_bpm_max"] == 0.0 and r["flat_tracking"]["absorbed_bpm_max"] < 1.0
