"""Deliberation's arousal estimators: the fitter, the features, selection by name, bad files.

Everything is seeded and runs without sleeping: the brain runs on a fake host whose world
clock the test sets.
"""

from __future__ import annotations

import json
import math
import random
from collections import Counter
from pathlib import Path
from typing import Any

import numpy as np
import pytest
from pydantic import ValidationError
from typer.testing import CliRunner

from common.messages.actuation import ActionStatus
from common.messages.physio import HeartRate
from services.deliberation.arousal_fit import fit_arousal, fit_logistic, read_log
from services.deliberation.arousal_model import (
    BUNDLED_PARAMS, COMPACT, FEATURES, ArousalModelError, ArousalParams, ArousalSettings, FittedArousal, RuleArousal,
    design_inputs, design_matrix, load_params, make_estimator, save_params,
)
from services.deliberation.brain import RobotBrain
from services.deliberation.config import DeliberationSettings
from tests.harness.brain_host import Host, SteppedClock


# -- the fitter ----------------------------------------------------------------------------------


def test_the_fitter_recovers_known_coefficients() -> None:
    rng = np.random.default_rng(7)
    n = 40_000
    x = np.column_stack([np.ones(n), rng.normal(0, 1, n), rng.normal(0, 2, n), rng.uniform(0, 1, n)])
    w = np.array([-0.5, 1.2, -0.8, 2.0])
    y = (rng.uniform(0, 1, n) < 1 / (1 + np.exp(-x @ w))).astype(float)
    got = fit_logistic(x, y, l2=1e-6)
    assert got == pytest.approx(w, abs=0.08)


def _rows(n: int, seed: int) -> list[dict[str, Any]]:
    """Rows where arousal is high when the heart is more than 6 bpm up (plus noise), on both sides."""
    rng = random.Random(seed)
    rows = []
    for i in range(n):
        delta, matched = rng.uniform(-4, 16), rng.random() < 0.5
        f = {k: 0.0 for k in FEATURES} | {"bias": 1.0, "delta": delta, "delta_mean_2s": delta,
                                           "matched": float(matched), "delta_x_matched": delta * matched}
        rows.append({"at": "grid" if i % 10 else "decision", "features": f,
                     "label": int(delta + rng.gauss(0, 1) > 6)})
    return rows


@pytest.mark.parametrize("design", ["binned", "compact"])
def test_the_fitted_thresholds_split_where_the_labels_do(design: str) -> None:
    params = fit_arousal(_rows(6000, 1), design=design)  # type: ignore[arg-type]
    assert params.design == design and len(params.coef) == len(design_inputs(design))  # type: ignore[arg-type]
    assert params.provenance["thresholds_on"] == {"matched": "grid+decisions", "unmatched": "grid+decisions"}
    model = FittedArousal(params)
    model.start_game(0.0)
    for t, delta in enumerate([2.0, 2.0, 2.0, 2.0]):
        assert model.sample(float(t), True, delta, "high") == "low"  # the rule's "high" is not used
    for t, delta in enumerate([11.0, 11.0, 11.0, 11.0], start=10):
        assert model.sample(float(t), True, delta, "low") == "high"
    assert model.probability is not None and model.probability > 0.9
    assert model.sample(20.0, True, None, "high") == "high"  # no rise to work from: physio's reading
    assert model.sample(20.5, False, None, "high") == "unknown"


# -- the features --------------------------------------------------------------------------------


def test_the_features_on_a_hand_built_timeline() -> None:
    est = RuleArousal()
    est.start_game(0.0)
    for i in range(0, 11):  # 2 Hz, the heart rising 2 bpm/s from the baseline, to t = 5 s
        t = 0.5 * i
        if t == 3.0:
            est.outcome(3.0, True)
        if t == 3.5:
            est.robot_act(3.2, "encourage")
            est.robot_act(3.4, "instruct.flip_back")
        assert est.sample(t, True, 2.0 * t, "low") == "low"
    f = est.features.last
    assert f is not None and list(f) == list(FEATURES)
    assert f["delta"] == 10.0
    assert f["delta_mean_2s"] == pytest.approx((7 + 8 + 9 + 10) / 4)  # the samples at 3.5-5.0 s
    assert f["slope_4s"] == pytest.approx(2.0)  # eight samples, 1.5-5.0 s
    assert (f["matched"], f["delta_x_matched"]) == (1.0, 10.0)
    assert f["match_quick"] == pytest.approx(math.exp(-2.0 / 1.5))
    assert f["match_recent"] == pytest.approx(math.exp(-2.0 / 4.0))
    assert f["match_fading"] == pytest.approx(math.exp(-2.0 / 15.0))
    assert f["mismatch_quick"] == f["mismatch_recent"] == f["mismatch_fading"] == 0.0
    assert f["mismatch_streak"] == 0.0
    assert f["support_recent"] == pytest.approx(math.exp(-1.8 / 6.0))
    assert f["instruct_recent"] == pytest.approx(math.exp(-1.6 / 6.0))
    assert f["since_outcome_s"] == 2.0

    est.outcome(6.0, False)
    est.outcome(7.0, False)
    assert est.sample(5.5, False, None, "unknown") == "unknown"  # an invalid sample: no features
    assert est.features.last is None
    est.sample(8.0, True, 4.0, "low")
    f = est.features.last
    assert f is not None
    assert (f["matched"], f["delta_x_matched"], f["match_recent"]) == (0.0, 0.0, 0.0)
    assert f["mismatch_recent"] == pytest.approx(math.exp(-1.0 / 4.0))
    assert f["mismatch_streak"] == 0.5  # two mismatches in a row, of at most four
    # The window holds 4.5-8.0 s: the samples at 4.5 and 5.0 s (9 and 10 bpm) and this one.
    assert f["delta_mean_2s"] == 4.0
    assert f["slope_4s"] == pytest.approx(np.polyfit([4.5, 5.0, 8.0], [9.0, 10.0, 4.0], 1)[0])

    est.start_game(20.0)
    est.sample(20.0, True, 1.0, "low")
    f = est.features.last
    assert f is not None and (f["slope_4s"], f["match_recent"], f["mismatch_streak"], f["support_recent"]) == (0, 0, 0, 0)
    assert f["since_outcome_s"] == 3600.0  # no round yet


def test_the_binned_design_puts_a_sample_in_its_cells() -> None:
    names = design_inputs("binned")
    assert len(names) == 8 + 2 * 13 + 2 * 13 * 11 and design_inputs("compact") == COMPACT
    after_match = {k: 0.0 for k in FEATURES} | {"bias": 1.0, "matched": 1.0, "since_outcome_s": 4.5,
                                                 "delta": 6.0, "delta_mean_2s": 5.5}
    before_any = {k: 0.0 for k in FEATURES} | {"bias": 1.0, "since_outcome_s": 3600.0, "delta_mean_2s": -1.0}
    x = design_matrix([after_match, before_any], "binned")
    on = [{names[j] for j in np.flatnonzero(row[8:]) + 8} for row in x]
    assert on == [{"matched_t4", "matched_t4_d5-6"}, {"unmatched_t40", "unmatched_t40_d<0"}]
    assert list(x[0, :8]) == [1.0, 6.0, 5.5, 0.0, 1.0, 0.0, 0.0, 0.0]


def test_the_rule_passes_physio_s_reading_on() -> None:
    est = RuleArousal()
    assert est.sample(0.0, True, 7.0, "high") == "high"
    assert est.sample(0.5, True, 1.0, "low") == "low"
    assert est.sample(1.0, False, None, "high") == "unknown"


# -- selection by name and bad files -------------------------------------------------------------


def test_the_config_selects_the_estimator_by_name() -> None:
    assert DeliberationSettings().arousal.model == "fitted"
    assert isinstance(make_estimator(DeliberationSettings(arousal={"model": "rule"}).arousal), RuleArousal)
    fitted = make_estimator(DeliberationSettings().arousal)
    assert isinstance(fitted, FittedArousal) and fitted.params == load_params(BUNDLED_PARAMS)
    assert fitted.params.design == "binned"
    with pytest.raises(ValidationError, match="unknown arousal model 'hmm'; valid: fitted, rule"):
        DeliberationSettings(arousal={"model": "hmm"})


def test_the_bundled_parameters_say_what_they_are() -> None:
    p = load_params(BUNDLED_PARAMS)
    assert p.design == "binned" and len(p.coef) == 320
    assert "simulated people" in p.provenance["fitted_on"] and "not self-reports" in p.provenance["fitted_on"]
    assert p.provenance["regenerate"].startswith("python -m benchmarks.physio --fit-arousal")
    assert p.provenance["seed_offset"] == 600  # disjoint from the benchmark's blocks at 0, 200, 400


def _good() -> dict[str, Any]:
    return json.loads(BUNDLED_PARAMS.read_text())


@pytest.mark.parametrize("change, message", [
    (lambda d: "{not json", r"not JSON \(line 1"),
    (lambda d: d | {"features": d["features"][:-1]}, r"binned design \(missing \['matched_t40_d13\+'\]"),
    (lambda d: d | {"features": d["features"] + ["heart_x"]}, r"unknown \['heart_x'\]"),
    (lambda d: d | {"features": list(reversed(d["features"]))}, "in another order"),
    (lambda d: d | {"design": "compact"}, r"this code's compact design \(missing \['delta_x_matched'"),
    (lambda d: d | {"design": "forest"}, r"design: Input should be 'compact' or 'binned'"),
    (lambda d: d | {"time_edges_s": [0.0, 2.0, 1.0]}, "time_edges_s: .*strictly increasing"),
    (lambda d: d | {"time_edges_s": [1.0, 2.0]}, "time_edges_s must start at 0"),
    (lambda d: d | {"coef": d["coef"][:3]}, "3 coefficients for 320 inputs"),
    (lambda d: d | {"coef": [float("nan")] * 320}, r"coef\.0: .*finite"),
    (lambda d: d | {"threshold_matched": 1.5}, r"threshold_matched: .*less than 1"),
    (lambda d: d | {"format": "sklearn.pickle"}, r"format: .*brian\.arousal\.logistic"),
    (lambda d: {k: v for k, v in d.items() if k != "coef"}, "coef: Field required"),
    (lambda d: [1, 2], "file: "),
])
def test_a_corrupt_parameter_file_is_refused_with_what_is_wrong(tmp_path: Path, change: Any, message: str) -> None:
    path = tmp_path / "params.json"
    data = change(_good())
    path.write_text(data if isinstance(data, str) else json.dumps(data))
    with pytest.raises(ArousalModelError, match=message) as err:
        load_params(path)
    assert str(path) in str(err.value)


def test_a_missing_parameter_file_is_named(tmp_path: Path) -> None:
    with pytest.raises(ArousalModelError, match="nowhere.json: no such parameter file"):
        make_estimator(ArousalSettings(model="fitted", params_file=tmp_path / "nowhere.json"))


def test_parameters_survive_a_round_trip(tmp_path: Path) -> None:
    p = load_params(BUNDLED_PARAMS)
    save_params(p, tmp_path / "p.json")
    assert load_params(tmp_path / "p.json") == p


# -- logs and the CLI ----------------------------------------------------------------------------


def _write_log(path: Path, rows: list[dict[str, Any]]) -> None:
    path.write_text("\n".join([json.dumps({"type": "header", "features": list(FEATURES)})]
                              + [json.dumps(r) for r in rows]) + "\n")


def test_a_bad_log_line_is_named(tmp_path: Path) -> None:
    rows = _rows(5, 2)
    del rows[3]["features"]["slope_4s"]
    _write_log(tmp_path / "log.jsonl", rows)
    with pytest.raises(ArousalModelError, match=r"log.jsonl:5: features missing \['slope_4s'\]"):
        read_log(tmp_path / "log.jsonl")
    rows = _rows(5, 2)
    rows[1]["label"] = "high"
    _write_log(tmp_path / "log.jsonl", rows)
    with pytest.raises(ArousalModelError, match="log.jsonl:3: 'label' must be 0 or 1"):
        read_log(tmp_path / "log.jsonl")
    (tmp_path / "old.jsonl").write_text(json.dumps({"type": "header", "features": ["bias", "delta"]}) + "\n")
    with pytest.raises(ArousalModelError, match="old.jsonl:1: the log's features"):
        read_log(tmp_path / "old.jsonl")


def test_the_cli_fits_a_log_and_refuses_a_corrupt_one(tmp_path: Path) -> None:
    from services.physio.cli import app

    _write_log(tmp_path / "log.jsonl", _rows(3000, 3))
    out = tmp_path / "fitted.json"
    result = CliRunner().invoke(app, ["fit-arousal", str(tmp_path / "log.jsonl"), "--out", str(out)])
    assert result.exit_code == 0, result.output
    assert isinstance(load_params(out), ArousalParams)
    (tmp_path / "bad.jsonl").write_text('{"features": {}}\nnot json\n')
    result = CliRunner().invoke(app, ["fit-arousal", str(tmp_path / "bad.jsonl"), "--out", str(out)])
    assert result.exit_code == 2
    assert "bad.jsonl:1: features missing" in " ".join(result.output.split())


# -- the brain uses the configured estimator -----------------------------------------------------


def _playing(host: Host) -> RobotBrain:
    brain = RobotBrain(host, "r1")  # type: ignore[arg-type]
    brain.request("start", "ida")
    g = brain.game
    assert g is not None and g.busy is not None
    brain.action(ActionStatus(command_id=g.busy, status="completed", t_ns=0))  # the greeting ends
    return brain


def _hr(delta: float, arousal: str) -> HeartRate:
    return HeartRate(t_ns=0, bpm=70.0 + delta, valid=True, baseline_bpm=70.0, delta_bpm=delta,
                     arousal=arousal)  # type: ignore[arg-type]


def test_the_brain_reads_arousal_with_the_configured_estimator() -> None:
    host = Host(clock=SteppedClock(), arousal={"model": "fitted"})
    brain = _playing(host)
    assert brain.arousal_model.name == "fitted" and brain.arousal_model_note is None
    twin = FittedArousal(load_params(BUNDLED_PARAMS))
    twin.start_game(0.0)
    twin.robot_act(0.0, "greet")
    for i, (delta, rule) in enumerate([(1.0, "low"), (6.5, "high"), (25.0, "high"), (3.0, "low")]):
        host.clock.t = 10.0 + 0.5 * i
        brain.heart_rate(_hr(delta, rule))
        assert brain.arousal == twin.sample(host.clock.t, True, delta, rule)
    assert brain.arousal_model.features.last == twin.features.last
    assert brain.game is not None and brain.game.user_state == ("stressed" if brain.arousal == "high" else "neutral")


def test_the_brain_tells_the_estimator_about_outcomes_and_behaviours() -> None:
    from common.game import N_CELLS
    from common.messages.vision import CardEvent, CellObservation

    host = Host(clock=SteppedClock(), outcome_settle_s=0.0)  # react at once: the reaction (a behaviour) follows the outcome
    brain = _playing(host)
    states = ["face_down"] * N_CELLS
    faces = {0: "cat", 1: "dog"}
    host.clock.t = 30.0
    brain.heart_rate(_hr(2.0, "low"))
    for cell in (0, 1):  # a mismatch
        states[cell] = "face_up"
        board = [CellObservation(state=st, face=faces.get(i) if st == "face_up" else None, confidence=0.9)  # type: ignore[arg-type]
                 for i, st in enumerate(states)]
        brain.card_event(CardEvent(event="card_flipped_up", cells=[cell], faces=[faces[cell]],  # type: ignore[arg-type]
                                   confidence=0.9, board=board, frame_ns=0))
    host.clock.t = 31.0
    brain.heart_rate(_hr(2.0, "low"))
    f = brain.arousal_model.features.last
    assert f is not None and f["since_outcome_s"] == 1.0 and f["matched"] == 0.0
    assert f["mismatch_streak"] == 0.25 and f["mismatch_recent"] == pytest.approx(math.exp(-1.0 / 4.0))
    # the rule policy answered the mismatch at once (instruct or encourage), and the estimator saw it start
    assert f["instruct_recent"] == pytest.approx(math.exp(-1.0 / 6.0)) or \
        f["support_recent"] == pytest.approx(math.exp(-1.0 / 6.0))


def test_with_the_rule_the_brain_keeps_physio_s_reading() -> None:
    brain = _playing(Host(clock=SteppedClock(), arousal={"model": "rule"}))
    assert brain.arousal_model.name == "rule"
    brain.heart_rate(_hr(30.0, "low"))
    assert brain.arousal == "low"
    brain.heart_rate(HeartRate(t_ns=0, valid=False, reason="no_contact"))
    assert brain.arousal == "unknown"


def test_a_bad_parameter_file_leaves_the_rule_in_charge_and_status_says_why(tmp_path: Path) -> None:
    bad = tmp_path / "broken.json"
    bad.write_text('{"format": "brian.arousal.logistic"')
    brain = _playing(Host(clock=SteppedClock(), arousal={"model": "fitted", "params_file": str(bad)}))
    assert brain.arousal_model.name == "rule"
    (note,) = [n for n in brain.notes() if "arousal model" in n]
    assert "'fitted' refused" in note and "broken.json: not JSON" in note and "using the rule" in note
    brain.heart_rate(_hr(9.0, "high"))
    assert brain.arousal == "high" and brain.game is not None and brain.game.user_state == "stressed"


# -- the benchmark's stand-in robot uses the same code -------------------------------------------


def test_the_benchmark_robot_reads_with_the_named_estimator_and_logs_its_features() -> None:
    import dataclasses

    from benchmarks.physio import DEFAULT_VARIANT, play_game
    from common.sim import load_profile

    profile = load_profile("default")
    rows: list[dict[str, Any]] = []
    rule = play_game(profile, 3, DEFAULT_VARIANT, log=rows)
    fitted = play_game(profile, 3, dataclasses.replace(DEFAULT_VARIANT, arousal_model="fitted"))
    again = play_game(profile, 3, dataclasses.replace(DEFAULT_VARIANT, arousal_model="fitted"))
    assert fitted.points == again.points
    assert [p.arousal for p in fitted.points] != [p.arousal for p in rule.points]
    kinds = Counter(r["at"] for r in rows)
    assert kinds["grid"] > 100 and kinds["decision"] > 5
    assert all(list(r["features"]) == list(FEATURES) and r["label"] in (0, 1) for r in rows)
    assert all(r["label"] == int(r["state"] in ("excited", "stressed")) for r in rows)
