"""The live policy's stage 1: the training presets are the one source, and its cache is keyed by them."""

from __future__ import annotations

from pathlib import Path

from services.deliberation.learned import (
    LearnedPolicySettings,
    MaxQPolicy,
    stage1_cache_path,
    stage1_hparams,
    stage2_hparams,
    train_stage1,
)
from services.deliberation.training import (
    MAXQ_STAGE1,
    MAXQ_STAGE1_EPISODES,
    EvalProtocol,
    learning_curve,
    refresh_root_values,
)


def test_the_live_policys_stage1_defaults_are_the_training_presets() -> None:
    s = LearnedPolicySettings()
    assert s.stage1_learner() == MAXQ_STAGE1
    assert s.stage1_episodes == MAXQ_STAGE1_EPISODES
    assert stage1_hparams(s).to_dict() == MAXQ_STAGE1.maxq_hparams().to_dict()
    # a person's values read like stage 1's where they are not stored
    assert stage2_hparams(s).initial_value == MAXQ_STAGE1.initial_value
    # and go on with stage 1's discount: the configured one, or that of the policy loaded
    assert stage2_hparams(s).gamma == MAXQ_STAGE1.gamma != 1.0
    assert stage2_hparams(s, gamma=0.9).gamma == 0.9


def test_the_stage1_cache_is_keyed_by_what_the_policy_was_trained_with(tmp_path: Path) -> None:
    base = LearnedPolicySettings()
    path = stage1_cache_path(base, tmp_path, seed=0)
    assert stage1_cache_path(LearnedPolicySettings(), tmp_path, seed=0) == path
    others = [stage1_cache_path(base, tmp_path, seed=1)]
    for change in ({"stage1_alpha": 0.2}, {"stage1_epsilon_decay": 0.99}, {"stage1_initial_value": 0.0},
                   {"stage1_episodes": 400}):
        others.append(stage1_cache_path(base.model_copy(update=change), tmp_path, seed=0))
    assert len({path, *others}) == len(others) + 1
    # what stage 2 does is not part of the key: the same stage 1 serves any on-line settings
    assert stage1_cache_path(base.model_copy(update={"relief_reward": 5.0}), tmp_path, seed=0) == path


def test_stage1_trained_on_first_use_is_brian_trains_agent_for_the_same_seed() -> None:
    settings = LearnedPolicySettings()
    ours = train_stage1(settings, seed=3, episodes=4, refresh_episodes=2)
    _, theirs = learning_curve("maxq", MAXQ_STAGE1, 3, 4, EvalProtocol(every=4, games=1))
    theirs = refresh_root_values(theirs, 3, episodes=2)
    assert ours.tables.v == theirs.tables.v
    assert ours.tables.c == theirs.tables.c
    assert ours.episodes_trained == theirs.episodes_trained == 6


def test_the_refresh_updates_families_the_greedy_policy_does_not_choose(stage1_policy: Path, tmp_path: Path) -> None:
    """After the refresh every available family's Root value in a common state has been updated."""
    policy = MaxQPolicy(LearnedPolicySettings(stage1_file=stage1_policy), tmp_path, seed=0)
    policy.load()
    agent = policy.stage1
    assert agent is not None
    root = agent.graph.task("Root")
    # two unmatched cards just turned over, the person not stressed
    obs = (3, 1, 2, 0, 0, 2)
    for family in ("Encourage", "Instruct", "Help"):
        key = ("Root", root.key(family, obs), family)
        assert key in agent.tables.c
    values = {f: agent.q("Root", obs, f) for f in ("Encourage", "Instruct", "Help")}
    # before the refresh Instruct and Help sat 14-16 below Encourage here
    assert max(values.values()) - min(values.values()) < 8.0, values


def test_brian_train_defaults_to_the_stage1_budget() -> None:
    import inspect

    from services.deliberation.cli import train

    assert inspect.signature(train).parameters["episodes"].default == MAXQ_STAGE1_EPISODES


def test_the_stage1_cache_key_covers_the_simulators_code(tmp_path, monkeypatch) -> None:
    import services.deliberation.learned as learned

    assert any(p.name == "env.py" for p in learned.TASK_SOURCES)
    assert all(p.is_absolute() for p in learned.TASK_SOURCES)  # wherever the process runs from
    fake = tmp_path / "env.py"
    fake.write_text("REWARD = -1\n")
    monkeypatch.setattr(learned, "TASK_SOURCES", (fake,))
    before = learned.stage1_training_key(learned.LearnedPolicySettings(), 0)
    fake.write_text("REWARD = -2\n")  # other dynamics: a cached policy must not be reused
    assert learned.stage1_training_key(learned.LearnedPolicySettings(), 0) != before
