"""Stage-1 training: the convergence measure, learning curves, ``brian train`` and its files, the benchmark's rules."""

from __future__ import annotations

import csv
import json
import statistics
from dataclasses import asdict
from pathlib import Path

import pytest
from typer.testing import CliRunner

from benchmarks import learning
from services.cli.main import app as brian
from services.deliberation.maxq import load_maxq
from services.deliberation.task.graph import memory_game_graph
from services.deliberation.task.models import load_user_model
from services.deliberation.training import (
    CONVERGENCE_BAND,
    CSV_FIELDS,
    EvalProtocol,
    EvalResult,
    LearnerSettings,
    TrainOptions,
    convergence_episode,
    evaluate_rule_policy,
    final_return,
    evaluate_agent,
    learning_curve,
    make_agent,
    make_env,
    moving_average,
    train_stage1,
)

EPISODES = list(range(0, 200, 10))


def test_moving_average_and_final_return() -> None:
    assert moving_average([1, 2, 3, 4, 5, 6], window=3) == [1, 1.5, 2, 3, 4, 5]
    assert final_return([0.0] * 8 + [10.0, 20.0], tail=0.2) == 15.0
    assert final_return([5.0], tail=0.2) == 5.0
    with pytest.raises(ValueError):
        final_return([])


def test_a_curve_converges_where_its_smoothed_return_enters_the_band_for_good() -> None:
    returns = [-500.0, -200.0, -80.0] + [30.0] * 17
    conv = convergence_episode(EPISODES, returns)
    # the 5-point average first lies within 10 of 30 once -80 has left the window
    assert conv == EPISODES[3 + 4]
    assert convergence_episode(EPISODES, [30.0] * 20) == 0


def test_an_overshoot_does_not_count_as_converged() -> None:
    returns = [-300.0] + [90.0] * 6 + [30.0] * 13  # climbs past the final return, then falls back
    conv = convergence_episode(EPISODES, returns)
    assert conv is not None and conv > EPISODES[6]


def test_the_band_is_absolute_so_returns_near_zero_or_positive_work() -> None:
    near_zero = [-50.0] * 5 + [1.0, -1.0] * 7 + [0.0]
    assert convergence_episode(EPISODES, near_zero) is not None
    wobbly = [0.0, 2 * CONVERGENCE_BAND + 40] * 10  # never settles within the band
    assert convergence_episode(EPISODES, wobbly, window=1) is None


def test_a_curve_that_ends_outside_the_band_has_not_converged() -> None:
    returns = [30.0] * 18 + [30.0, -200.0]
    assert convergence_episode(EPISODES, returns) is None
    with pytest.raises(ValueError):
        convergence_episode(EPISODES, returns[:-1])


def test_learning_curves_are_reproducible_from_the_seed() -> None:
    protocol = EvalProtocol(every=4, games=2)
    settings = LearnerSettings(alpha=0.2, epsilon_decay=0.9, initial_value=1.0)
    for algorithm in ("maxq", "flat"):
        a, agent_a = learning_curve(algorithm, settings, 3, 8, protocol)
        b, agent_b = learning_curve(algorithm, settings, 3, 8, protocol)
        assert a.episodes == [0, 4, 8] and a.returns == b.returns and a.entries == b.entries
        assert a.entries == sorted(a.entries) and a.train_steps > 0
        assert agent_a.table_entries() == agent_b.table_entries() == a.entries[-1]


def test_the_rule_policy_baseline_is_deterministic() -> None:
    first = evaluate_rule_policy(make_env(), [1, 2, 3])
    assert first == evaluate_rule_policy(make_env(), [1, 2, 3])
    assert len(first.returns) == 3 and first.steps > 8


def small_options(out: Path) -> TrainOptions:
    return TrainOptions(out_dir=out, seeds=(0,), maxq_episodes=6, flat_episodes=6, maxq_eval_every=3,
                        flat_eval_every=3, eval_games=2, refresh_episodes=2)


def test_train_stage1_writes_the_policy_the_curves_and_the_figure(tmp_path: Path) -> None:
    starts, episodes = [], []
    result = train_stage1(small_options(tmp_path / "out"), on_start=lambda label, n: starts.append((label, n)),
                          on_episode=lambda done, latest: episodes.append(done))
    assert [n for _, n in starts] == [6, 6] and episodes == [1, 2, 3, 4, 5, 6] * 2
    agent = load_maxq(result.policy, memory_game_graph())
    assert agent.episodes_trained == 6 + 2 and agent.table_entries() > 0  # training, then the refresh
    rows = list(csv.reader(result.csv.open()))
    assert tuple(rows[0]) == CSV_FIELDS
    assert [(r[0], r[2]) for r in rows[1:]] == [(a, e) for a in ("maxq", "flat") for e in ("0", "3", "6")]
    assert result.plot.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert set(result.summary()) == {"maxq", "flat"}


def test_brian_train_runs_with_a_progress_bar_and_json_summary(tmp_path: Path) -> None:
    out = tmp_path / "t"
    res = CliRunner().invoke(brian, ["train", "--out", str(out), "--seeds", "1", "--episodes", "4",
                                     "--flat-episodes", "4", "--eval-games", "1", "--eval-points", "2", "--json"])
    assert res.exit_code == 0, res.output
    summary = json.loads(res.stdout.strip().splitlines()[-1])
    assert Path(summary["policy"]).exists() and Path(summary["plot"]).exists() and "maxq" in summary
    assert sorted(p.name for p in out.iterdir()) == ["learning_curve.csv", "learning_curve.png", "maxq_policy.json.gz"]


def test_brian_train_defaults_to_the_data_dir(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    from services.deliberation.cli import _default_out

    monkeypatch.setenv("BRIAN_COMMON__DATA_DIR", str(tmp_path))
    assert _default_out() == tmp_path / "training"


def test_fit_user_model_from_a_simulated_log(tmp_path: Path) -> None:
    log, out = tmp_path / "log.jsonl", tmp_path / "fitted.yaml"
    res = CliRunner().invoke(brian, ["train", "simulate-log", str(log), "--games", "5"])
    assert res.exit_code == 0, res.output
    res = CliRunner().invoke(brian, ["train", "fit-user-model", str(log), "--out", str(out)])
    assert res.exit_code == 0, res.output
    fitted = load_user_model(out)
    assert fitted.repeat_question == load_user_model().repeat_question
    assert all(sum(row.values()) == pytest.approx(1.0, abs=1e-3) for row in fitted.bigram.values())


def test_fit_user_model_names_a_bad_record(tmp_path: Path) -> None:
    log = tmp_path / "log.jsonl"
    log.write_text('{"robot": "help", "person": "dance"}\n')
    res = CliRunner().invoke(brian, ["train", "fit-user-model", str(log), "--out", str(tmp_path / "x.yaml")])
    assert res.exit_code == 2 and "unknown person action 'dance'" in res.output
    assert not (tmp_path / "x.yaml").exists()


def test_the_sweep_skips_configurations_by_one_rule_for_both_learners() -> None:
    plan = learning.Plan()
    grid, skipped = learning.sweep_grid(plan)
    for row in skipped:
        episodes = plan.episodes(row["algorithm"])
        assert row["epsilon_decay"] ** episodes > learning.MAX_FINAL_EPSILON
    for algorithm, s in grid:
        assert s.epsilon_decay ** plan.episodes(algorithm) <= learning.MAX_FINAL_EPSILON
    per = {a: {(s.alpha, s.initial_value) for b, s in grid if b == a} for a in ("maxq", "flat")}
    assert per["maxq"] == per["flat"]  # the same alphas and initial values for both


def test_the_sweep_prefers_the_faster_of_equally_good_configurations() -> None:
    rows = [{"final_return": 40.0, "episodes_to_converge": 900.0},
            {"final_return": 37.0, "episodes_to_converge": 300.0},
            {"final_return": 20.0, "episodes_to_converge": 50.0},
            {"final_return": 39.0, "episodes_to_converge": None}]
    assert learning.choose(rows) == rows[1]


def test_the_fresh_score_chooses_by_the_final_agents_return_on_games_no_curve_has_seen(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """A configuration that does well on the tuning games and badly on fresh ones (what the 20
    tuning games' curve rewards by chance) loses to one that does well on fresh games, for both
    learners, with ``--score fresh``; the curve score keeps the old choice."""
    from tests.harness.fake_sweep import run_fake_sweep

    lucky = learning.LearnerSettings(alpha=0.2, epsilon_decay=0.98, initial_value=1.0)  # in both grids
    sound = learning.LearnerSettings(alpha=0.05, epsilon_decay=0.99, initial_value=0.0)
    curve = lambda s, seed: 60.0 if s == lucky else 50.0 if s == sound else 10.0  # noqa: E731
    fresh = lambda s, seed: 30.0 if s == lucky else 45.0 if s == sound else 5.0  # noqa: E731
    specs: list[learning.RunSpec] = []
    by_curve = run_fake_sweep(monkeypatch, curve, learning.sweep_grid, None, fresh)
    by_fresh = run_fake_sweep(monkeypatch, curve, learning.sweep_grid, None, fresh, by="fresh", specs=specs)
    for algorithm in ("maxq", "flat"):
        assert learning.settings_of(by_curve[algorithm]["chosen"]) == lucky
        assert learning.settings_of(by_fresh[algorithm]["chosen"]) == sound
        chosen = by_fresh[algorithm]["chosen"]
        assert chosen["fresh_return"] == 45.0 and chosen["final_return"] == 50.0
        assert [row["fresh_return"] for row in by_fresh[algorithm]["pass1"]][:2] == [45.0, 30.0]
    assert by_fresh["score"] == "fresh" and by_curve["score"] == "curve"
    # every run of the fresh sweep, of both learners, plays the same fresh games
    assert {spec.fresh_seeds for spec in specs} == {learning.fresh_seeds()}
    assert {spec.test_seeds for spec in specs} == {()}  # no test games, so no other execution mode either
    assert len(learning.fresh_seeds()) == learning.SWEEP_FRESH_GAMES


def test_a_run_plays_its_fresh_games_once_with_the_final_agent_and_nothing_else() -> None:
    settings = learning.LearnerSettings(alpha=0.1, epsilon_decay=0.9, initial_value=1.0)
    protocol = EvalProtocol(every=5, games=1, seed_base=learning.SWEEP_EVAL_BASE)
    for algorithm in ("maxq", "flat"):
        r = learning.run_one(learning.RunSpec(algorithm, settings, 0, 10, protocol, fresh_seeds=(2_500_000, 2_500_001)))
        assert r.fresh is not None and len(r.fresh.returns) == 2
        assert r.test is None and r.test_hierarchical_greedy is None and r.refreshed_test is None
        _, agent = learning_curve(algorithm, settings, 0, 10, protocol)  # the same run, replayed
        again = evaluate_agent(agent, make_env(), (2_500_000, 2_500_001))
        assert again.returns == r.fresh.returns


def test_choosing_by_a_score_some_configurations_lack_is_refused() -> None:
    rows = [{"final_return": 40.0, "fresh_return": 30.0, "episodes_to_converge": 300.0},
            {"final_return": 30.0, "fresh_return": None, "episodes_to_converge": 200.0}]
    with pytest.raises(ValueError, match="1 of 2 configurations"):
        learning.choose(rows, "fresh")
    assert learning.choose(rows) == rows[0]


def test_the_fresh_games_are_disjoint_from_every_other_set() -> None:
    fresh = set(learning.fresh_seeds())
    plan = learning.Plan()
    others = (set(plan.protocol("maxq").seeds()) | set(plan.for_sweep().protocol("flat").seeds())
              | {plan.test_seed_base + k for k in range(plan.test_games)}
              | {b + k for b in (4_000_000, 5_000_000) for k in range(200)})
    assert not fresh & others
    from services.deliberation.training import REFRESH_SEED_BASE
    assert not fresh & set(range(REFRESH_SEED_BASE, REFRESH_SEED_BASE + 1000))
    assert all(s < REFRESH_SEED_BASE for s in fresh)


def test_the_curve_score_needs_no_fresh_games(monkeypatch: pytest.MonkeyPatch) -> None:
    from tests.harness.fake_sweep import run_fake_sweep

    specs: list[learning.RunSpec] = []
    result = run_fake_sweep(monkeypatch, lambda s, seed: s.alpha, learning.sweep_grid, None, specs=specs)
    assert all(spec.test_seeds == () for spec in specs)
    assert all(row["fresh_return"] is None for row in result["maxq"]["pass1"])
    with pytest.raises(ValueError, match="score"):
        learning.choose(result["maxq"]["pass1"], "median")


def test_the_decision_takes_the_fastest_admissible_candidate_near_the_best_admissible_one(
        monkeypatch: pytest.MonkeyPatch) -> None:
    """Every candidate on every decision seed, scored on the fresh games; the rule's own choice (the
    fastest within the tolerance) is passed over when the check refuses it, the check is asked only
    as far as the rule needs, and a learner without a check gets the plain rule."""
    from tests.harness.fake_sweep import fake_runs

    LS = learning.LearnerSettings
    best, fast, incumbent, poor = (LS(alpha=0.8, epsilon_decay=0.98), LS(alpha=0.4, epsilon_decay=0.99),
                                   LS(alpha=0.1, epsilon_decay=0.995, gamma=0.9), LS(alpha=0.2, epsilon_decay=0.995))
    fresh = {best: 44.0, fast: 41.0, incumbent: 43.5, poor: 30.0}
    converge = {best: 1500, fast: 750, incumbent: 1100, poor: 100}
    specs: list[learning.RunSpec] = []
    fake_runs(monkeypatch, lambda s, seed: 0.0, lambda s, seed: fresh[s] + (seed - 104.5) / 10, specs,
              converge=converge.__getitem__)
    asked: list[tuple[str, learning.LearnerSettings]] = []

    def admissible(algorithm, s):
        asked.append((algorithm, s))
        return {"ok": algorithm != "maxq" or s != fast, "why": "test"}

    cands = {"maxq": (best, fast, incumbent, poor), "flat": (best, fast, incumbent, poor)}
    out = learning.decide(learning.Plan(), None, lambda _: None, ("maxq", "flat"), cands, admissible)
    assert learning.settings_of(out["maxq"]["chosen"]) == incumbent  # fast refused; best is slower
    assert learning.settings_of(out["flat"]["chosen"]) == fast  # the plain rule: within 5 of 44, fastest
    assert asked == [("maxq", best), ("maxq", fast), ("maxq", incumbent), ("flat", best), ("flat", fast)]
    assert [c["ok"] for c in out["maxq"]["checks"]] == [True, False, True]
    assert len(specs) == 8 * len(learning.DECISION_SEEDS)
    assert {sp.seed for sp in specs} == set(learning.DECISION_SEEDS) and len(learning.DECISION_SEEDS) >= 10
    assert {sp.fresh_seeds for sp in specs} == {learning.fresh_seeds()}
    row = next(r for r in out["maxq"]["finalists"] if learning.settings_of(r) == best)
    assert row["fresh_return"] == pytest.approx(44.0) and len(row["per_seed_fresh"]) == len(learning.DECISION_SEEDS)
    assert row["episodes_to_converge"] == 1500
    # the window is measured from the best *admissible* score: refusing the top one lets in a fast
    # row within 5 of the best admissible one that is not within 5 of the top
    rows = [{"fresh_return": 50.0, "episodes_to_converge": 900.0, "name": "top"},
            {"fresh_return": 46.0, "episodes_to_converge": 1000.0, "name": "next"},
            {"fresh_return": 42.0, "episodes_to_converge": 100.0, "name": "fast"}]
    assert learning.choose_admissible(rows, "fresh", lambda r: r["name"] != "top")["name"] == "fast"
    assert learning.choose(rows, "fresh")["name"] == "top"
    with pytest.raises(ValueError, match="none of 4 configurations is admissible"):
        learning.choose_admissible(out["maxq"]["finalists"], "fresh", lambda r: False)
    assert learning.choose_admissible(out["flat"]["finalists"], "fresh", lambda r: True) == \
        learning.choose(out["flat"]["finalists"], "fresh")


def test_each_preset_is_a_decision_candidate_and_the_others_are_discount_sweep_configurations() -> None:
    from services.deliberation.training import FLAT_STAGE1, MAXQ_STAGE1

    grid, _ = learning.discount_grid(learning.Plan())
    for algorithm, preset in (("maxq", MAXQ_STAGE1), ("flat", FLAT_STAGE1)):
        cands = learning.DECISION_CANDIDATES[algorithm]
        assert preset in cands and len(set(cands)) == len(cands)
        # all but the last (the incumbent, the preset before the fresh-scored chain) are from the discount sweep
        assert all((algorithm, s) in grid for s in cands[:-1])
        assert (algorithm, cands[-1]) not in grid
    assert MAXQ_STAGE1 == learning.DECISION_CANDIDATES["maxq"][-1]  # the decision kept MAXQ's (session 9)
    assert FLAT_STAGE1 != learning.DECISION_CANDIDATES["flat"][-1]  # and changed flat Q's


@pytest.mark.parametrize(("result", "ok"), [(1.0, True), (5.0, True), (5.5, False), (None, False)])
def test_a_maxq_candidate_is_admitted_when_stage_2_personalises_from_it_within_the_limit(
        monkeypatch: pytest.MonkeyPatch, tmp_path: Path, result: float | None, ok: bool) -> None:
    from services.deliberation import learned, personalisation

    candidate = learning.LearnerSettings(alpha=0.3, epsilon_decay=0.99, initial_value=1.0)
    trained, played = [], []
    monkeypatch.setattr(learned, "ensure_stage1",
                        lambda policy, d, seed: trained.append((policy, seed)) or (None, tmp_path / "s1.json.gz"))

    def figures(policy, d, seeds, games):
        played.append((policy, tuple(seeds), games))
        return {"personalisation_games": result, "settled": {}, "median_games": {}}

    monkeypatch.setattr(personalisation, "personalisation_figures", figures)
    out = learning.personalises("maxq", candidate)
    assert out["ok"] is ok and out["personalisation_games"] == result
    assert trained[0][0].stage1_learner() == candidate and trained[0][1] == 0  # trained as the robot's
    policy, seeds, n = played[0]
    assert policy.stage1_file == tmp_path / "s1.json.gz" and policy.alpha == 0.3
    assert seeds == learning.PERSONALISATION_SEEDS and n == 15
    assert learning.personalises("flat", candidate) == {"ok": True}  # flat Q is not deployed


def test_a_maxq_candidate_is_checked_with_every_default_the_preset_gives_the_robot() -> None:
    """Stage 2's learning rate defaults to stage 1's alpha: a candidate is checked with its own, as
    it would run if it were the preset (a check at the preset's alpha passed a candidate that,
    deployed, did not personalise)."""
    import inspect

    from services.deliberation import learned
    from services.deliberation.learned import LearnedPolicySettings
    from services.deliberation.training import MAXQ_STAGE1

    assert learning.deployed_policy_settings(MAXQ_STAGE1) == LearnedPolicySettings()
    candidate = learning.LearnerSettings(alpha=0.4, epsilon_decay=0.99, initial_value=1.0, alpha_decay=0.9985,
                                         alpha_floor=0.1)
    policy = learning.deployed_policy_settings(candidate)
    assert policy.stage1_learner() == candidate and policy.alpha == 0.4
    # every default the preset gives: the stage-1 fields and stage 2's alpha, nothing else
    source = inspect.getsource(learned.LearnedPolicySettings)
    following = {line.split(":")[0].strip() for line in source.splitlines() if "default=MAXQ_STAGE1." in line
                 or "= MAXQ_STAGE1." in line}
    assert following == {f"stage1_{k}" for k in asdict(candidate)} | {"alpha"}


def _played(returns: list[float]) -> EvalResult:
    return EvalResult(mean_return=sum(returns) / len(returns), undesired=0.0, steps=0.0, truncated=0.0,
                      returns=tuple(returns))


def test_the_test_game_comparison_pairs_games_and_separately_spans_the_seeds() -> None:
    maxq = [_played([10.0, 20.0, 30.0, 40.0]), _played([12.0, 22.0, 28.0, 42.0])]
    flat = [_played([9.0, 22.0, 26.0, 40.0]), _played([11.0, 20.0, 28.0, 38.0])]  # per game: +1, 0, +2, +2
    c = learning.compare_on_test_games(maxq, flat)
    paired = c["paired_per_game"]
    assert paired["games"] == 4 and paired["mean_difference"] == pytest.approx(1.25)
    assert paired["maxq_better_games"] == 3 and paired["flat_better_games"] == 0  # one game is level
    low, high = paired["ci95"]
    assert low < 1.25 < high
    seeds = c["over_seeds"]
    assert seeds["mean_difference"] == pytest.approx(1.25) and seeds["ci95"][0] < 1.25 < seeds["ci95"][1]
    with pytest.raises(ValueError):
        learning.compare_on_test_games(maxq, [_played([1.0, 2.0])])


def test_maxq_is_evaluated_in_either_execution_mode_on_the_same_games() -> None:
    env = make_env()
    agent = make_agent("maxq", LearnerSettings(alpha=0.2, epsilon_decay=0.9, initial_value=1.0), 4, env)
    for episode in range(10):
        agent.train_episode(env, seed=4 if episode == 0 else None)
    seeds = [7, 8]
    recursive = evaluate_agent(agent, env, seeds)
    assert evaluate_agent(agent, env, seeds) == recursive  # seeded games, no learning: the same play
    greedy = evaluate_agent(agent, env, seeds, mode="hierarchical_greedy")
    assert len(greedy.returns) == 2 and agent.episodes_trained == 10


def test_a_maxq_run_is_also_measured_as_deployed_after_the_refresh_games(monkeypatch: pytest.MonkeyPatch) -> None:
    calls: list[tuple[str, object]] = []
    real_refresh, real_evaluate = learning.refresh_root_values, learning.evaluate_agent

    def refresh(agent, seed, **kw):
        calls.append(("refresh", seed))
        return real_refresh(agent, seed, episodes=3)

    def evaluate(agent, env, seeds, **kw):
        calls.append(("evaluate", tuple(seeds)))
        return real_evaluate(agent, env, seeds, **kw)

    monkeypatch.setattr(learning, "refresh_root_values", refresh)
    monkeypatch.setattr(learning, "evaluate_agent", evaluate)
    protocol = EvalProtocol(every=5, games=2, seed_base=500)
    settings = LearnerSettings(alpha=0.2, epsilon_decay=0.9, initial_value=1.0)
    spec = learning.RunSpec("maxq", settings, 4, 10, protocol, test_seeds=(900, 901))
    # no refresh games (the default): the deployed agent is the curve's, nothing more is played
    monkeypatch.setattr(learning, "REFRESH_EPISODES", 0)
    plain = learning.run_one(spec)
    assert ("refresh", 4) not in calls and plain.refreshed_eval is None and plain.refreshed_test is None
    assert "deployed" not in learning.algorithm_figures([plain], rule_eval_return=0.0)
    calls.clear()
    monkeypatch.setattr(learning, "REFRESH_EPISODES", 3)
    maxq = learning.run_one(spec)
    # the curve's agent is tested first, then refreshed with the run's seed, then tested again
    assert calls[-3:] == [("refresh", 4), ("evaluate", (500, 501)), ("evaluate", (900, 901))]
    assert maxq.refreshed_eval is not None and len(maxq.refreshed_test.returns) == 2
    flat = learning.run_one(learning.RunSpec("flat", settings, 4, 10, protocol, test_seeds=(900, 901)))
    assert flat.refreshed_eval is None and flat.refreshed_test is None
    figures = learning.algorithm_figures([maxq], rule_eval_return=0.0)["deployed"]
    assert figures["test_return"] == pytest.approx(round(maxq.refreshed_test.mean_return, 2))
    assert figures["eval_return_before"] == pytest.approx(round(maxq.curve.returns[-1], 2))
    assert "deployed" not in learning.algorithm_figures([flat], rule_eval_return=0.0)


def test_the_further_games_are_disjoint_from_every_other_set() -> None:
    from services.deliberation.training import REFRESH_SEED_BASE

    plan = learning.Plan()
    further = {plan.further_seed_base + k for k in range(plan.further_games)}
    others = (set(plan.protocol("maxq").seeds()) | set(plan.protocol("flat").seeds())
              | set(plan.for_sweep().protocol("maxq").seeds()) | set(learning.fresh_seeds())
              | {plan.test_seed_base + k for k in range(plan.test_games)}
              | {b + k for b in (4_000_000, 5_000_000) for k in range(1000)}  # earlier sessions' selections
              | set(range(REFRESH_SEED_BASE, REFRESH_SEED_BASE + 1000)))
    assert len(further) == plan.further_games == 900
    assert not further & others


def test_the_further_games_are_played_by_the_curves_agent_and_compared_paired(monkeypatch: pytest.MonkeyPatch) -> None:
    # A refresh that changes the agent (3 games; REFRESH_EPISODES is also the function's default,
    # fixed when it was defined) must not reach the further games.
    real_refresh = learning.refresh_root_values
    monkeypatch.setattr(learning, "REFRESH_EPISODES", 3)
    monkeypatch.setattr(learning, "refresh_root_values",
                        lambda agent, seed, **kw: real_refresh(agent, seed, episodes=3))
    protocol = EvalProtocol(every=5, games=1, seed_base=500)
    settings = LearnerSettings(alpha=0.2, epsilon_decay=0.9, initial_value=1.0)
    further = (950, 951, 952)
    runs = {a: learning.run_one(learning.RunSpec(a, settings, 4, 10, protocol, test_seeds=(900, 901),
                                                 further_seeds=further)) for a in ("maxq", "flat")}
    for algorithm, r in runs.items():
        _, agent = learning_curve(algorithm, settings, 4, 10, protocol)  # the same run, replayed
        assert evaluate_agent(agent, make_env(), further).returns == r.further.returns
    maxq = runs["maxq"]  # the refresh did run, after the further games, and changed the play
    assert maxq.refreshed_test is not None and maxq.refreshed_test.returns != maxq.test.returns
    plan = learning.Plan(seeds=(4,), test_games=2, test_seed_base=900, further_games=3, further_seed_base=950)
    rule = evaluate_rule_policy(make_env(), (900, 901))
    fig = learning.figures(plan, [runs["maxq"], runs["flat"]], rule, rule, {"date": "-"}, 1.0)
    paired = fig["final_return_comparison"]["further_paired_per_game"]
    expected = statistics.fmean(runs["maxq"].further.returns) - statistics.fmean(runs["flat"].further.returns)
    assert paired["games"] == 3 and paired["mean_difference"] == pytest.approx(round(expected, 2))
    assert fig["policy_vs_rule"]["maxq_further_return"] == pytest.approx(round(runs["maxq"].further.mean_return, 2))
    assert fig["policy_vs_rule"]["flat_further_return"] == pytest.approx(round(runs["flat"].further.mean_return, 2))
