"""The discount as a learner setting: it reaches both learners alike, the discount sweep builds the
same grid for both, and every evaluation is the undiscounted game return whatever the discount."""

from __future__ import annotations

import csv
from dataclasses import asdict, replace
from pathlib import Path

import pytest

from benchmarks import learning
from services.deliberation.maxq import FlatQAgent, MaxQAgent
from services.deliberation.training import (
    Curve,
    LearnerSettings,
    evaluate_agent,
    make_agent,
    make_env,
    write_curves_csv,
)
from tests.harness.fake_sweep import run_fake_sweep

DISCOUNTED = LearnerSettings(alpha=0.2, epsilon_decay=0.9, initial_value=1.0, gamma=0.98)


def test_the_discount_reaches_both_learners() -> None:
    assert DISCOUNTED.maxq_hparams().gamma == DISCOUNTED.flat_hparams().gamma == 0.98
    env = make_env()
    assert make_agent("maxq", DISCOUNTED, 0, env).hparams.gamma == make_agent("flat", DISCOUNTED, 0, env).hparams.gamma
    assert "gamma=0.98" in DISCOUNTED.label() and "gamma" not in replace(DISCOUNTED, gamma=1.0).label()


def _replay_undiscounted(agent: MaxQAgent | FlatQAgent, seed: int) -> tuple[float, float]:
    """One greedy game played by hand: its plain sum of rewards, and the same discounted per second."""
    env = make_env()
    obs, _ = env.reset(seed=seed)
    controller = agent.start(obs)
    total, discounted, elapsed = 0.0, 0.0, 0.0
    while not controller.done:
        obs, reward, terminated, truncated, info = env.step(controller.act())
        controller.observe(float(reward), obs, terminated, truncated, info["duration"])
        total += float(reward)
        discounted += DISCOUNTED.gamma**elapsed * float(reward)
        elapsed += info["duration"]
    return total, discounted


@pytest.mark.parametrize("algorithm", ["maxq", "flat"])
def test_evaluation_is_the_undiscounted_game_return_whatever_the_discount(algorithm: str) -> None:
    env = make_env()
    agent = make_agent(algorithm, DISCOUNTED, 5, env)  # type: ignore[arg-type]
    for episode in range(4):
        agent.train_episode(env, seed=5 if episode == 0 else None)
    seeds = [11, 12]
    result = evaluate_agent(agent, env, seeds)
    replayed = [_replay_undiscounted(agent, seed) for seed in seeds]
    assert list(result.returns) == pytest.approx([total for total, _ in replayed])
    # the check has teeth: the discounted return of these games is far from the plain one
    assert all(abs(total - discounted) > 1.0 for total, discounted in replayed)


def test_the_discount_sweep_builds_the_same_grid_for_both_learners() -> None:
    grid, skipped = learning.discount_grid(learning.Plan())
    assert not skipped
    assert learning.DISCOUNT_GAMMAS[0] == 1.0 and all(0.0 < g <= 1.0 for g in learning.DISCOUNT_GAMMAS)
    for algorithm in ("maxq", "flat"):
        configs = [s for a, s in grid if a == algorithm]
        bases = learning.discount_bases(algorithm)  # type: ignore[arg-type]
        assert all(b.gamma == 1.0 for b in bases) and len(set(bases)) == len(bases)
        assert len(configs) == len(set(configs)) == len(bases) * len(learning.DISCOUNT_GAMMAS)
        assert {s.gamma for s in configs} == set(learning.DISCOUNT_GAMMAS)
        assert {replace(s, gamma=1.0) for s in configs} == set(bases)  # nothing but the discount varies
        for s in configs:
            assert learning.settings_of({**asdict(s), "final_return": 0.0}) == s


def test_the_discount_sweep_sends_its_undiscounted_bases_to_pass_2(monkeypatch: pytest.MonkeyPatch) -> None:
    def score(s: LearnerSettings, seed: int) -> float:
        # a discount does well on seed 100 only; undiscounted does a little better over both seeds
        return 60.0 - 100 * s.gamma if seed == 100 else 50.0 - 200 * (1 - s.gamma) * 10

    result = run_fake_sweep(monkeypatch, score, learning.discount_grid, learning.discount_bases)
    for algorithm in ("maxq", "flat"):
        finals = [learning.settings_of(row) for row in result[algorithm]["finalists"]]
        assert all(b in finals for b in learning.discount_bases(algorithm))  # type: ignore[arg-type]
        assert all(len(row["seeds"]) == 2 for row in result[algorithm]["finalists"])
        assert learning.settings_of(result[algorithm]["chosen"]).gamma == 1.0


def test_the_curves_csv_records_the_discount(tmp_path: Path) -> None:
    curve = Curve("flat", 0, DISCOUNTED, episodes=[0], returns=[1.0], undesired=[0.0], entries=[3])
    with write_curves_csv([curve], tmp_path / "c.csv").open() as handle:
        rows = list(csv.DictReader(handle))
    assert float(rows[0]["gamma"]) == 0.98
