"""The bi-gram user model: simulation reproduces it, the fitter recovers it, bad data files are named."""

from __future__ import annotations

import json
import random
from collections import Counter, defaultdict
from pathlib import Path

import pytest
import yaml

from services.deliberation.task.env import MemoryGameAssistEnv
from services.deliberation.task.models import (
    ACTIONS,
    ERROR_MODELS_FILE,
    MOVES,
    USER_MODEL_FILE,
    fit_bigram,
    load_error_models,
    load_user_model,
    read_interaction_log,
    write_user_model,
)
from services.deliberation.task.spaces import PRIMITIVES, ROBOT_KINDS, A
from services.deliberation.training import simulate_interaction_log
from tests.unit.task.support import situation, user_model

# A table unlike the shipped one, without the two questions the board can turn into a plain
# request for help (what is this card, with none up; where is its partner, with two up), so
# that what the person does is exactly the table's draw.
ROW = {"move": 0.6, "ask_recall": 0.1, "ask_identify": 0.0, "ask_localise": 0.0, "ask_help": 0.1, "idle": 0.2}
TABLE = {kind: dict(ROW) for kind in ROBOT_KINDS}
TABLE["celebrate"] = {"move": 0.3, "ask_recall": 0.05, "ask_identify": 0.0, "ask_localise": 0.0, "ask_help": 0.05,
                      "idle": 0.6}
TABLE["instruct_flip"] = {"move": 0.95, "ask_recall": 0.0, "ask_identify": 0.0, "ask_localise": 0.0, "ask_help": 0.05,
                          "idle": 0.0}
CHI2_LIMIT = 20.5  # p = 0.001 at 5 degrees of freedom; fewer cells are tested against the same limit


def simulated_pairs(model, steps: int, seed: int) -> list[tuple[str, str]]:
    env = MemoryGameAssistEnv(user_model=model)
    rng = random.Random(seed)
    env.reset(seed=seed)
    out = []
    for _ in range(steps):
        _, _, terminated, truncated, info = env.step(rng.randrange(len(PRIMITIVES)))
        out.append((info["kind"], info["person_act"]))
        if terminated or truncated:
            env.reset()
    return out


def test_simulation_reproduces_the_bigram_table() -> None:
    model = user_model(bigram=TABLE, repeat_question=0.0)
    counts: dict[str, Counter] = defaultdict(Counter)
    for kind, act in simulated_pairs(model, 25_000, seed=5):
        counts[kind]["move" if act in MOVES else act] += 1
    tested = 0
    for kind, row in TABLE.items():
        n = sum(counts[kind].values())
        if n < 300:
            continue
        total = sum(row.values())
        chi2 = 0.0
        for action in ACTIONS:
            expected = n * row[action] / total
            if expected == 0:
                assert counts[kind][action] == 0, (kind, action)
            else:
                chi2 += (counts[kind][action] - expected) ** 2 / expected
        assert chi2 < CHI2_LIMIT, (kind, chi2, dict(counts[kind]))
        tested += 1
    assert tested >= 8


def test_a_question_the_board_does_not_allow_becomes_a_plain_request_for_help() -> None:
    only_identify = {a: (1.0 if a == "ask_identify" else 0.0) for a in ACTIONS}
    model = user_model(bigram={k: only_identify for k in ROBOT_KINDS}, repeat_question=0.0)
    env = situation(MemoryGameAssistEnv(user_model=model))  # nothing face up
    assert env.step(A["instruct_flip_cards"])[4]["person_act"] == "ask_help"


def test_an_unanswered_question_is_repeated_at_the_models_rate() -> None:
    model = user_model(bigram={k: {a: (1.0 if a == "move" else 0.0) for a in ACTIONS} for k in ROBOT_KINDS},
                       repeat_question=0.6)
    repeats = 0
    for seed in range(400):
        env = situation(MemoryGameAssistEnv(user_model=model), seed=seed, question="ask_recall", answer_known=True)
        repeats += env.step(A["instruct_flip_cards"])[4]["person_act"] == "ask_recall"
    assert abs(repeats / 400 - 0.6) < 4 * (0.6 * 0.4 / 400) ** 0.5


@pytest.mark.parametrize("known", [True, False])
def test_a_repeated_question_keeps_whether_the_robot_knows_its_answer(known: bool) -> None:
    # The same question about the same card: what the robot remembers has not changed.
    model = user_model(bigram={k: {a: (1.0 if a == "move" else 0.0) for a in ACTIONS} for k in ROBOT_KINDS},
                       repeat_question=1.0)
    for seed in range(60):
        env = situation(MemoryGameAssistEnv(user_model=model), seed=seed, question="ask_recall", answer_known=known)
        assert env.step(A["instruct_flip_cards"])[4]["person_act"] == "ask_recall"
        assert env._p.answer_known is known, seed


def test_the_fitter_recovers_a_known_table_from_logs_the_env_generated(tmp_path: Path) -> None:
    model = user_model(bigram=TABLE, repeat_question=0.0)
    log = tmp_path / "log.jsonl"
    n = simulate_interaction_log(log, games=250, seed=1, user_model=model)
    pairs = read_interaction_log(log)
    assert len(pairs) == n
    fitted = fit_bigram(pairs, prior=model, smoothing=0.0)
    per_kind = Counter(kind for kind, _ in pairs)
    checked = 0
    for kind, row in TABLE.items():
        total = sum(row.values())
        assert sum(fitted[kind].values()) == pytest.approx(1.0)
        if per_kind[kind] >= 600:
            for action in ACTIONS:
                assert fitted[kind][action] == pytest.approx(row[action] / total, abs=0.045), (kind, action)
            checked += 1
    assert checked >= 7


def test_rows_without_data_keep_the_priors_probabilities_and_smoothing_fills_cells() -> None:
    prior = load_user_model()
    fitted = fit_bigram([("celebrate", "flip"), ("celebrate", "idle")], prior=prior, smoothing=1.0)
    row = prior.bigram["encourage"]
    assert fitted["encourage"] == pytest.approx({a: row[a] / sum(row.values()) for a in ACTIONS})
    assert fitted["celebrate"]["move"] == pytest.approx(2 / 8) and fitted["celebrate"]["ask_help"] == pytest.approx(1 / 8)


def test_the_fitter_rejects_unknown_kinds_and_actions_by_name() -> None:
    with pytest.raises(ValueError, match="unknown robot action kind 'dance'"):
        fit_bigram([("dance", "flip")])
    with pytest.raises(ValueError, match="unknown person action 'sing'"):
        fit_bigram([("help", "sing")])


def test_a_bad_log_line_is_named(tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    log.write_text(json.dumps({"robot": "help", "person": "flip"}) + "\n\n" + json.dumps({"robot": "help"}) + "\n")
    with pytest.raises(ValueError, match=r"log\.jsonl:3: not an interaction record"):
        read_interaction_log(log)
    log.write_text("{not json\n")
    with pytest.raises(ValueError, match=r":1: not an interaction record"):
        read_interaction_log(log)


def test_a_fitted_model_file_loads_back(tmp_path: Path) -> None:
    table = fit_bigram([("help", "ask_recall")] * 3 + [("help", "remove")], smoothing=0.0)
    out = tmp_path / "fitted.yaml"
    write_user_model(load_user_model(), table, out)
    again = load_user_model(out)
    assert again.bigram["help"] == {"move": 0.25, "ask_recall": 0.75, "ask_identify": 0.0, "ask_localise": 0.0,
                                    "ask_help": 0.0, "idle": 0.0}
    assert again.match == load_user_model().match and again.affect == load_user_model().affect


def test_the_shipped_files_load() -> None:
    um, em = load_user_model(), load_error_models()
    assert tuple(um.actions) == ACTIONS and set(um.bigram) == set(ROBOT_KINDS)
    assert len(em.vision.identity_rate) == 4 and len(em.vision.count_rate) == 3


def _write(tmp_path: Path, source: Path, change) -> Path:
    data = yaml.safe_load(source.read_text())
    change(data)
    path = tmp_path / f"bad-{len(list(tmp_path.iterdir()))}.yaml"
    path.write_text(yaml.safe_dump(data))
    return path


def _set(path: str, value):
    def change(data: dict) -> None:
        *parents, last = path.split(".")
        for p in parents:
            data = data[p]
        if value is None:
            del data[last]
        else:
            data[last] = value
    return change


@pytest.mark.parametrize(("change", "named"), [
    (_set("repeat_question", 1.5), "repeat_question"),
    (_set("bigram.help_wrong", None), "bigram lacks rows for robot action kinds ['help_wrong']"),
    (_set("bigram.dance", dict(ROW)), "bigram row 'dance' is not a robot action kind"),
    (_set("bigram.help", {"move": 1.0}), "bigram row 'help' must give every action"),
    (_set("bigram.help", {**ROW, "idle": -0.1}), "bigram row 'help' needs non-negative weights"),
    (_set("actions", ["move", "idle"]), "actions must be"),
    (_set("match.cap", 2.0), "match.cap"),
    (_set("affect.relief", {"dance": 0.2}), "relief names unknown behaviour families ['dance']"),
    (_set("max_steps", None), "max_steps"),
    (_set("colour", "blue"), "colour"),
])
def test_a_bad_user_model_file_names_the_field(tmp_path: Path, change, named: str) -> None:
    path = _write(tmp_path, USER_MODEL_FILE, change)
    with pytest.raises(ValueError) as err:
        load_user_model(path)
    assert str(path) in str(err.value) and named in str(err.value)


@pytest.mark.parametrize(("change", "named"), [
    (_set("vision.identity_rate", [[1.0] * 4] * 3), "vision.identity_rate"),
    (_set("vision.identity_rate", [[1.0] * 4] * 3 + [[1.0, 1.0, 1.0, 1.5]]), "identity_rate is a 4x4 grid"),
    (_set("vision.count_rate", [0.9, 0.9]), "vision.count_rate"),
    (_set("vision.count_rate", [0.9, 0.9, 1.2]), "count_rate holds three rates in [0, 1]"),
    (_set("speech.recognition_rate", {"mean": 0.8}), "recognition_rate needs exactly 'mean' and 'sd'"),
    (_set("speech.recognition_rate", {"mean": 1.8, "sd": 0.1}), "mean lies in [0, 1]"),
    (_set("user_state.accuracy", 2.0), "user_state.accuracy"),
    (_set("user_state", None), "user_state"),
])
def test_a_bad_error_models_file_names_the_field(tmp_path: Path, change, named: str) -> None:
    path = _write(tmp_path, ERROR_MODELS_FILE, change)
    with pytest.raises(ValueError) as err:
        load_error_models(path)
    assert str(path) in str(err.value) and named in str(err.value)


def test_unreadable_and_invalid_yaml_files_are_named(tmp_path: Path) -> None:
    with pytest.raises(ValueError, match="cannot read .*missing.yaml"):
        load_user_model(tmp_path / "missing.yaml")
    bad = tmp_path / "bad.yaml"
    bad.write_text("bigram: [unclosed\n")
    with pytest.raises(ValueError, match="bad.yaml is not valid YAML"):
        load_error_models(bad)
