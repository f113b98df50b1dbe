"""The learners' schedule options (exploration floor, annealed alpha): defaults unchanged, honoured by
both learners alike, and the schedules sweep builds the same grid for both."""

from __future__ import annotations

import math
from dataclasses import asdict

import pytest

from benchmarks import learning
from services.deliberation.maxq import FlatQAgent, MaxQAgent
from services.deliberation.training import FLAT_STAGE1, MAXQ_STAGE1, LearnerSettings, make_agent, make_env

CONSTANT = {"kind": "constant", "unit": "episode", "rate": 1.0}


def _eps(decay: float) -> dict:
    return {"kind": "exponential", "start": 1.0, "end": 0.0, "rate": decay, "unit": "episode"}


def test_the_defaults_are_the_old_constant_alpha_and_plain_exponential_epsilon() -> None:
    old_maxq = LearnerSettings(alpha=0.1, epsilon_decay=0.995, initial_value=1.0)  # the presets before the options
    old_flat = LearnerSettings(alpha=0.025, epsilon_decay=0.99975, initial_value=0.0)
    for s in (LearnerSettings(), old_maxq, old_flat):
        assert (s.epsilon_floor, s.alpha_decay) == (0.0, 1.0)
        maxq, flat = s.maxq_hparams().to_dict(), s.flat_hparams().to_dict()
        assert maxq["alpha"] == flat["alpha"] == {**CONSTANT, "start": s.alpha, "end": s.alpha}
        assert maxq["epsilon_by_level"][:3] == [_eps(s.epsilon_decay)] * 3
        assert flat["epsilon"] == _eps(s.epsilon_decay)
        assert maxq["epsilon_by_level"][3] == {**CONSTANT, "start": 0.0, "end": 0.0}  # the 3rd level is greedy
    assert old_maxq.label() == "alpha=0.1 decay=0.995 init=1"


def test_the_presets_schedules_reach_the_learners() -> None:
    for preset in (MAXQ_STAGE1, FLAT_STAGE1):
        maxq, flat = preset.maxq_hparams(), preset.flat_hparams()
        assert maxq.alpha == flat.alpha == preset.alpha_schedule()
        assert maxq.epsilon_by_level[:3] == (flat.epsilon,) * 3 == (preset.epsilon(),) * 3
        assert flat.epsilon.end == preset.epsilon_floor


SCHEDULED = LearnerSettings(alpha=0.2, epsilon_decay=0.9, initial_value=1.0, epsilon_floor=0.05, alpha_decay=0.8,
                            alpha_floor=0.02)


def test_both_learners_get_the_same_floored_epsilon_and_annealed_alpha() -> None:
    maxq, flat = SCHEDULED.maxq_hparams(), SCHEDULED.flat_hparams()
    assert maxq.alpha == flat.alpha == SCHEDULED.alpha_schedule()
    assert maxq.epsilon_by_level[:3] == (flat.epsilon,) * 3
    for t in (0, 1, 5, 50, 10_000):
        assert flat.epsilon.value(t) == pytest.approx(0.05 + 0.95 * 0.9**t)
        assert flat.alpha.value(t) == pytest.approx(0.02 + 0.18 * 0.8**t)
    assert "eps_floor=0.05" in SCHEDULED.label() and "alpha_floor=0.02" in SCHEDULED.label()
    assert SCHEDULED.maxq_hparams().to_dict() != LearnerSettings(alpha=0.2, epsilon_decay=0.9,
                                                                 initial_value=1.0).maxq_hparams().to_dict()


def test_the_agents_read_their_rates_from_the_schedules_by_episode() -> None:
    env = make_env()
    maxq = make_agent("maxq", SCHEDULED, 0, env)
    flat = make_agent("flat", SCHEDULED, 0, env)
    assert isinstance(maxq, MaxQAgent) and isinstance(flat, FlatQAgent)
    greedy_task = next(name for name in maxq.graph.tasks if maxq.graph.level(name) == 3)
    for episodes in (0, 3, 10_000):
        maxq.restore(maxq.tables, episodes, {"Root": 7})
        flat.restore(flat.q_table, episodes, {})
        eps, alpha = 0.05 + 0.95 * 0.9**episodes, 0.02 + 0.18 * 0.8**episodes
        assert maxq.epsilon("Root") == pytest.approx(eps) and flat.epsilon() == pytest.approx(eps)
        assert maxq.alpha("Root") == pytest.approx(alpha) and flat.alpha() == pytest.approx(alpha)
        assert maxq.epsilon(greedy_task) == 0.0
    assert maxq.epsilon("Root") > 0.0  # the floor: exploration never stops


def _values(agent: MaxQAgent | FlatQAgent) -> dict:
    if isinstance(agent, MaxQAgent):
        return {**{("v", k): v for k, v in agent.tables.v.items()}, **{("c", k): v for k, v in agent.tables.c.items()}}
    return dict(agent.q_table)


@pytest.mark.parametrize("algorithm", ["maxq", "flat"])
def test_an_annealed_alpha_is_the_one_the_updates_use(algorithm: str) -> None:
    """Alpha falls to ~0 after the first episode: later episodes leave every learned value where it was."""
    frozen = LearnerSettings(alpha=0.5, epsilon_decay=0.9, alpha_decay=1e-12, alpha_floor=0.0)
    env = make_env()
    agent = make_agent(algorithm, frozen, 1, env)  # type: ignore[arg-type]
    agent.train_episode(env, seed=1)
    before = _values(agent)
    assert any(abs(v) > 1.0 for v in before.values())
    for _ in range(2):
        agent.train_episode(env)
    after = _values(agent)
    assert all(math.isclose(after[k], v, abs_tol=1e-6) for k, v in before.items())


def test_invalid_schedule_options_are_refused() -> None:
    for bad in ({"epsilon_floor": -0.1}, {"epsilon_floor": 1.0}, {"alpha_decay": 0.0}, {"alpha_decay": 1.5},
                {"alpha": 0.1, "alpha_decay": 0.9, "alpha_floor": 0.2}):
        with pytest.raises(ValueError):
            LearnerSettings(**bad)
    LearnerSettings(alpha=0.1, alpha_floor=0.5)  # a floor without a decay is ignored, not refused


def test_the_schedules_sweep_builds_the_same_grid_for_both_learners() -> None:
    plan = learning.Plan()
    grid, skipped = learning.schedule_grid(plan)
    assert not skipped
    per = {a: [s for b, s in grid if b == a] for a in ("maxq", "flat")}
    options = len(learning.SCHEDULE_EPSILON_FLOORS) * len(learning.SCHEDULE_ALPHA_FLOORS)
    assert learning.alpha_decay_for(2000) == 0.9985 and learning.alpha_decay_for(20000) == 0.99985
    for algorithm, configs in per.items():
        bases = learning.SCHEDULE_BASES[algorithm]
        assert len(configs) == len(set(configs)) == len(bases) * options
        # the bases themselves are in it, exactly as the old sweep ran them
        for alpha, decay, init in bases:
            assert LearnerSettings(alpha=alpha, epsilon_decay=decay, initial_value=init) in configs
        decay = learning.alpha_decay_for(plan.episodes(algorithm))  # type: ignore[arg-type]
        assert {s.alpha_decay for s in configs} == {1.0, decay}
        assert {s.epsilon_floor for s in configs} == set(learning.SCHEDULE_EPSILON_FLOORS)
        # alpha's excess over its floor is at most MAX_FINAL_EPSILON of its start at the end of the budget
        assert decay ** plan.episodes(algorithm) <= learning.MAX_FINAL_EPSILON * 1.01  # type: ignore[arg-type]
        for s in configs:
            assert learning.settings_of({**asdict(s), "final_return": 0.0}) == s


def test_the_grid_is_the_old_one_with_alpha_0_8_added() -> None:
    grid, skipped = learning.sweep_grid(learning.Plan())
    assert len(grid) == 154 and len(skipped) == 42  # 132 and 36 before session 9 (22 and 6 per alpha)
    assert {s.alpha for _, s in grid} == {0.0125, 0.025, 0.05, 0.1, 0.2, 0.4, 0.8}
    assert all(s.epsilon_floor == 0.0 and s.alpha_decay == 1.0 for _, s in grid)


def test_the_refresh_learns_at_the_start_of_an_annealed_alpha() -> None:
    """After stage 1 an annealed alpha is near its floor; the refresh uses the schedule's start (constant)."""
    import copy

    from services.deliberation.training import refresh_root_values

    env = make_env()
    annealed = make_agent("maxq", SCHEDULED, 2, env)
    assert isinstance(annealed, MaxQAgent)
    for episode in range(2):
        annealed.train_episode(env, seed=2 if episode == 0 else None)
    annealed.restore(annealed.tables, 10_000, annealed.visits)  # alpha at its floor
    constant = MaxQAgent(annealed.graph, LearnerSettings(alpha=SCHEDULED.alpha, epsilon_decay=0.9,
                                                         initial_value=1.0).maxq_hparams(), seed=2)
    constant.restore(copy.deepcopy(annealed.tables), annealed.episodes_trained, annealed.visits)
    refresh_root_values(annealed, 2, episodes=2)
    refresh_root_values(constant, 2, episodes=2)
    assert annealed.tables.c == constant.tables.c and annealed.tables.v == constant.tables.v
    assert annealed.hparams.alpha == SCHEDULED.alpha_schedule()  # the agent keeps its own schedule


def test_the_schedules_sweep_sends_its_bases_to_pass_2(monkeypatch: pytest.MonkeyPatch) -> None:
    """Pass 2 runs the pass-1 best three and every base, and the choice is made among them."""
    from tests.harness.fake_sweep import run_fake_sweep

    def score(s, seed: int) -> float:
        # the bases do badly on seed 100 and well on 101; a floor of 0.05 does well on both
        value = 10.0 * s.epsilon_floor * 100 if seed == 100 else 50.0 - 100 * s.epsilon_floor
        return value + (0.0 if s.alpha_decay == 1.0 else -1.0)

    result = run_fake_sweep(monkeypatch, score, learning.schedule_grid, learning.schedule_bases)
    for algorithm in ("maxq", "flat"):
        finals = [learning.settings_of(row) for row in result[algorithm]["finalists"]]
        bases = learning.schedule_bases(algorithm)  # type: ignore[arg-type]
        assert all(b in finals for b in bases) and len(finals) == len(set(finals)) <= 3 + len(bases)
        assert all(len(row["seeds"]) == 2 for row in result[algorithm]["finalists"])
        chosen = learning.settings_of(result[algorithm]["chosen"])
        assert chosen.epsilon_floor == 0.05  # 47.5 over both seeds, against 25 for the bases


def test_the_live_policys_stage1_mirrors_the_schedule_options_and_keys_its_cache_by_them(tmp_path) -> None:
    from services.deliberation.learned import LearnedPolicySettings, stage1_cache_path

    base = LearnedPolicySettings()
    assert base.stage1_learner() == MAXQ_STAGE1
    path = stage1_cache_path(base, tmp_path, seed=0)
    others = {stage1_cache_path(base.model_copy(update=change), tmp_path, seed=0)
              for change in ({"stage1_epsilon_floor": 0.0}, {"stage1_alpha_decay": 1.0}, {"stage1_alpha_floor": 0.01},
                             {"stage1_gamma": 1.0})}
    assert path not in others and len(others) == 4
