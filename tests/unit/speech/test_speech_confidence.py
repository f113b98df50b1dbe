"""Confidence and N-best scoring (services/speech/confidence.py, calibration.py) on hand-made decoder results."""

from __future__ import annotations

import math

import numpy as np
import pytest

from services.speech.calibration import auroc, fit, fit_logistic
from services.speech.confidence import FEATURES, Calibration, CalibrationError, features, meaning_mass, score
from services.speech.decoder import Candidate, RawResult, WordSeg
from services.speech.language import Meaning, default_language

LANG = default_language()
B2 = Meaning("recall", (("cell", "B2"),))
D2 = Meaning("recall", (("cell", "D2"),))
YES = Meaning("yes")


def raw(words: str, nbest: list[tuple[str, float]], posterior: float = 0.9, acoustic: float = -0.003) -> RawResult:
    ws = tuple(words.split())
    segs = tuple(WordSeg(w, posterior, i * 0.2, (i + 1) * 0.2, acoustic * 20) for i, w in enumerate(ws))
    cands = tuple(Candidate(tuple(s.split()), LANG.parse(s.split()), ls) for s, ls in nbest)
    return RawResult(ws, LANG.parse(ws), segs, cands, 100)


def test_nbest_mass_is_merged_per_meaning_so_synonyms_do_not_split_it() -> None:
    r = raw("yes", [("yes", -0.30), ("yeah", -0.31), ("okay", -0.32), ("no", -0.40)])
    mass = meaning_mass(r, temperature=0.05)
    assert sum(mass.values()) == pytest.approx(1.0)
    assert mass[YES] > 0.85 and mass[Meaning("no")] < 0.15


def test_partial_paths_in_the_nbest_take_mass_from_the_best_meaning() -> None:
    clean = meaning_mass(raw("what was at b two", [("what was at b two", -0.3)]), 0.05)
    partial = meaning_mass(raw("what was at b two", [("what was at", -0.29), ("what was at b two", -0.3)]), 0.05)
    assert clean[B2] == 1.0 and partial[B2] < 0.5 and None in partial


def test_no_words_or_an_incomplete_best_path_is_rejected() -> None:
    cal = Calibration()
    assert score(RawResult((), None), LANG, cal).reason == "no speech decoded"
    r = RawResult(("where", "is", "the"), None, (), (), 50)
    s = score(r, LANG, cal)
    assert s.rejected and s.reason == "no complete grammar path" and s.hypotheses == ()


def test_alternatives_share_what_the_best_leaves_in_proportion_to_their_mass() -> None:
    r = raw("what was at b two", [("what was at b two", -0.30), ("what was at d two", -0.32), ("what was at c two", -0.40)])
    cal = Calibration(temperature=0.05)
    s = score(r, LANG, cal, use="calibrated", n_best=3)
    mass = meaning_mass(r, 0.05)
    p = s.hypotheses[0].confidence
    assert s.hypotheses[0].meaning == B2 and p == pytest.approx(cal.probability(features(r, 0.05)))
    rest = mass[D2] + mass[Meaning("recall", (("cell", "C2"),))]
    for h in s.hypotheses[1:]:
        assert h.confidence == pytest.approx((1 - p) * mass[h.meaning] / rest)
    assert sum(h.confidence for h in s.hypotheses) == pytest.approx(1.0)
    assert all(len(h.word_confidences) == len(h.words) for h in s.hypotheses)


@pytest.mark.parametrize("use", ["nbest", "calibrated", "word_mean"])
def test_hypotheses_are_best_first_by_the_published_confidence(use) -> None:
    # the decoded path says D2, the lattice's N-best prefers B2 in three phrasings; with a
    # calibrated p below 0.5 and weak word posteriors an alternative's share can exceed the best
    r = raw("what was at d two", [("what was at b two", -0.300), ("what card was at b two", -0.301),
                                  ("what was under b two", -0.302), ("what was at d two", -0.33),
                                  ("what was at c two", -0.34)], posterior=0.3)
    cal = Calibration(temperature=0.05, weights=(1.0,) + (0.0,) * (len(FEATURES) - 1), bias=-2.0)
    s = score(r, LANG, cal, use=use, n_best=3)
    confs = [h.confidence for h in s.hypotheses]
    assert confs == sorted(confs, reverse=True), [(h.meaning, h.confidence) for h in s.hypotheses]
    assert {h.meaning for h in s.hypotheses} >= {B2, D2}
    # the decoded meaning first: an alternative's calibrated or word-mean figure is a leftover
    # share, capped at the decoded meaning's, not an estimate that could outrank it
    assert s.hypotheses[0].meaning == D2 and s.hypotheses[0].words == r.words


@pytest.mark.parametrize("use", ["calibrated", "word_mean"])
def test_an_unsure_decode_with_one_alternative_is_confirmed_not_replaced_by_it(use) -> None:
    from common.messages.speech import Hypothesis, Utterance
    from services.deliberation.clarification import ClarificationSettings, Clarifier

    r = raw("what was at d two", [("what was at d two", -0.30), ("what was at b two", -0.31)], posterior=0.5)
    cal = Calibration(temperature=0.05, weights=(1.0,) + (0.0,) * (len(FEATURES) - 1), bias=-1.3)
    s = score(r, LANG, cal, use=use, reject_below=0.2, n_best=3)
    assert not s.rejected and s.hypotheses[0].meaning == D2
    assert all(h.confidence <= s.hypotheses[0].confidence for h in s.hypotheses)
    hyps = [Hypothesis(words=list(h.words), word_confidences=[0.5] * len(h.words), intent=h.meaning.intent,
                       slots=dict(h.meaning.slots), confidence=h.confidence) for h in s.hypotheses]
    out = Clarifier(ClarificationSettings()).on_utterance(Utterance(utterance_id="u", start_ns=1, end_ns=2,
                                                                    hypotheses=hyps))
    assert out.kind == "confirm"  # the robot asks; before, it acted on B2 at 0.75 unasked


def test_phrasing_variants_of_another_meaning_do_not_outweigh_the_decoded_meaning() -> None:
    r = raw("what was at d two", [("what was at b two", -0.30), ("what card was at b two", -0.30),
                                  ("what was under b two", -0.30), ("what was at d two", -0.31)])
    mass = meaning_mass(r, 0.05)
    assert mass[D2] == pytest.approx(mass[B2]) == pytest.approx(0.5)
    s = score(r, LANG, Calibration(temperature=0.05), use="nbest")
    assert [h.meaning for h in s.hypotheses] == [D2, B2]


def test_n_best_keeps_the_most_confident_meanings() -> None:
    c2, a2 = Meaning("recall", (("cell", "C2"),)), Meaning("recall", (("cell", "A2"),))
    r = raw("what was at d two", [("what was at c two", -0.30), ("what was at a two", -0.31),
                                  ("what was at b two", -0.32), ("what was at d two", -0.33)])
    s = score(r, LANG, Calibration(temperature=0.05), use="nbest", n_best=3)
    assert [h.meaning for h in s.hypotheses] == [D2, c2, a2]


def test_the_best_path_outranked_by_the_lattice_keeps_the_best_complete_score() -> None:
    # the lattice scores "b two" above the decoded "d two": the decoded path is the search's best
    # complete sentence, so it has at least that sentence's mass and stays first
    r = raw("what was at d two", [("what was at b two", -0.30), ("what was at d two", -0.34), ("what was at", -0.25)])
    mass = meaning_mass(r, 0.05)
    assert mass[D2] == pytest.approx(mass[B2]) and mass[None] > mass[D2]
    s = score(r, LANG, Calibration(temperature=0.05), use="nbest")
    assert [h.meaning for h in s.hypotheses] == [D2, B2]
    assert s.hypotheses[0].confidence == pytest.approx(mass[D2]) and mass[D2] > 0.0


def test_a_best_path_missing_from_the_nbest_still_has_mass_and_leads() -> None:
    r = raw("where is the other bell", [("where is the other", -0.10), ("where is the other fish", -0.45)])
    bell, fish = Meaning("localise", (("card", "bell"),)), Meaning("localise", (("card", "fish"),))
    mass = meaning_mass(r, 0.05)
    assert mass[bell] == pytest.approx(mass[fish]) and mass[bell] > 0.0 and sum(mass.values()) == pytest.approx(1.0)
    s = score(r, LANG, Calibration(temperature=0.05), use="nbest")
    assert s.hypotheses[0].meaning == bell and s.hypotheses[0].confidences["nbest"] > 0.0


def test_the_configured_confidence_fills_the_hypothesis_and_all_are_kept() -> None:
    r = raw("yes", [("yes", -0.3), ("no", -0.35)], posterior=0.7)
    cal = Calibration(temperature=0.05)
    mass = meaning_mass(r, 0.05)
    expected = {"calibrated": cal.probability(features(r, 0.05)), "nbest": mass[YES], "word_mean": 0.7}
    for use in ("calibrated", "nbest", "word_mean"):
        best = score(r, LANG, cal, use=use).hypotheses[0]
        assert best.meaning == YES
        assert best.confidences == pytest.approx(expected)
        assert best.confidence == pytest.approx(expected[use])
        assert best.word_confidences == (0.7,)


def test_a_result_below_the_rejection_threshold_is_rejected_with_its_confidence() -> None:
    cal = Calibration(weights=(1.0,) + (0.0,) * (len(FEATURES) - 1))
    r = raw("what was at b two", [("what was at", -0.2), ("what was at b two", -0.3)])
    s = score(r, LANG, cal, reject_below=0.5)
    assert s.rejected and s.reason.startswith("low confidence") and s.features


def test_features_name_the_slots_of_the_meaning() -> None:
    f = dict(zip(FEATURES, features(raw("what was at b two", [("what was at b two", -0.3)]), 0.05)))
    assert f["has_cell"] == 1.0 and f["has_card"] == 0.0 and f["word_mean"] == pytest.approx(0.9)


def test_calibration_files_round_trip_and_refuse_other_features(tmp_path) -> None:
    cal = Calibration(0.02, tuple(float(i) for i in range(len(FEATURES))), 0.5, (0.1,) * len(FEATURES),
                      (2.0,) * len(FEATURES), {"note": "test"})
    cal.save(tmp_path / "c.json")
    assert Calibration.load(tmp_path / "c.json") == cal
    (tmp_path / "bad.json").write_text('{"features": ["x"], "temperature": 1, "weights": [], "bias": 0, "mean": [], "scale": []}')
    with pytest.raises(ValueError, match="refit"):
        Calibration.load(tmp_path / "bad.json")
    # only the shipped file may be missing (an uncalibrated model, noted); a named one must exist
    assert "missing" in Calibration.load(tmp_path / "none.json", missing_ok=True).meta["note"]
    with pytest.raises(CalibrationError, match="none.json does not exist"):
        Calibration.load(tmp_path / "none.json")


def _shipped() -> dict:
    import json

    from services.speech.confidence import CALIBRATION_FILE

    return json.loads(CALIBRATION_FILE.read_text())


@pytest.mark.parametrize(("text", "says"), [
    ("{}", "no features, temperature, weights, bias, mean, scale"),
    ("", "not readable JSON"),
    ("{not json", "not readable JSON"),
    ("[1, 2]", "JSON object is needed"),
    ("__temperature0", "temperature and scale must be positive"),
    ("__short_weights", "weights must be a list of 6 numbers"),
    ("__nan_bias", "bias must be a finite number"),
    ("__string_scale", r"scale\[0\] must be a finite number"),
])
def test_a_malformed_calibration_file_is_a_clear_error_naming_it(tmp_path, text: str, says: str) -> None:
    import json

    d = _shipped()
    edits = {"__temperature0": ("temperature", 0), "__short_weights": ("weights", [1.0]),
             "__nan_bias": ("bias", float("nan")), "__string_scale": ("scale", ["x"] + d["scale"][1:])}
    if text in edits:
        key, value = edits[text]
        d[key] = value
        text = json.dumps(d)
    f = tmp_path / "cal.json"
    f.write_text(text)
    with pytest.raises(CalibrationError, match=says) as err:
        Calibration.load(f)
    assert str(f) in str(err.value)


def test_the_shipped_calibration_loads() -> None:
    cal = Calibration.load()
    assert cal.meta.get("training_segments", 0) > 0 and cal.temperature > 0


def test_auroc_of_known_orderings() -> None:
    assert auroc([0.9, 0.8, 0.1, 0.2], [1, 1, 0, 0]) == 1.0
    assert auroc([0.1, 0.2, 0.9, 0.8], [1, 1, 0, 0]) == 0.0
    assert auroc([0.5, 0.5], [1, 0]) == 0.5
    assert math.isnan(auroc([0.5], [1]))


def test_logistic_fit_recovers_a_separating_direction() -> None:
    rng = np.random.default_rng(0)
    x = rng.standard_normal((400, 2))
    y = (x[:, 0] - 0.5 * x[:, 1] + 0.3 * rng.standard_normal(400) > 0).astype(float)
    w, b, m, s = fit_logistic(x, y, l2=0.1)
    p = 1 / (1 + np.exp(-(b + ((x - m) / s) @ w)))
    assert w[0] > 0 > w[1]
    assert auroc(p, y) > 0.95


def test_fitting_on_results_labels_right_and_wrong_meanings() -> None:
    right = [(raw("what was at b two", [("what was at b two", -0.3)], 0.95, -0.002), B2) for _ in range(20)]
    wrong = [(raw("what was at b two", [("what was at b two", -0.3), ("what was at", -0.29)], 0.7, -0.006), D2)
             for _ in range(20)]
    oog = [(raw("what was at b two", [("what was", -0.2)], 0.6, -0.008), None) for _ in range(20)]
    cal = fit(right + wrong + oog, temperatures=(0.05,), meta={"corpus": "toy"})
    assert cal.meta["training_auroc"] > 0.95 and cal.meta["corpus"] == "toy"
    assert cal.probability(features(right[0][0], 0.05)) > cal.probability(features(oog[0][0], 0.05))
