"""Stage 2 (on-line, per person), the policy queryable's state parsing, and clarification's benefit."""

from __future__ import annotations

import statistics
from pathlib import Path

import pytest

from services.deliberation.clarification_eval import evaluate
from services.deliberation.learned import (
    RELIEF_COUNT_TABLE,
    RELIEF_TABLE,
    LearnedPolicySettings,
    MaxQPolicy,
    Update,
    parse_state,
)
from services.deliberation.personalisation import (
    PREFERENCES,
    PROBE,
    PersonalisationRun,
    SimulatedHeart,
    new_policy,
    personalise,
)
from services.deliberation.policy import Situation
from services.deliberation.store import Entry


@pytest.fixture
def policy(stage1_policy: Path, tmp_path: Path) -> MaxQPolicy:
    p = MaxQPolicy(LearnedPolicySettings(stage1_file=stage1_policy), tmp_path, seed=0)
    p.load()
    return p


def test_clarification_acts_wrongly_far_less_often_than_acting_on_the_best_hypothesis() -> None:
    fig = evaluate(requests=1500, seed=3)
    assert fig.blind_wrong > 0.1
    assert fig.clarified_wrong < 0.6 * fig.blind_wrong
    assert fig.clarified_unserved < 0.02
    assert 0 < fig.extra_turns_per_request < 1.5


SEEDS = (1, 2, 3, 4, 5)
"""The simulated people of each profile: the benchmark's first five (not picked by outcome)."""
HANDFUL = 8
"""Games each person plays."""


def _runs(stage1_policy: Path, tmp_path: Path, profile: str, online: bool = True,
          **settings_: object) -> list[PersonalisationRun]:
    settings = LearnedPolicySettings(stage1_file=stage1_policy, online=online, **settings_)
    return [personalise(new_policy(settings, tmp_path, seed), profile, HANDFUL, seed) for seed in SEEDS]


@pytest.mark.parametrize("profile", ["relieved_by_help", "relieved_by_instruction", "relieved_by_encouragement"])
def test_within_a_handful_of_games_each_persons_policy_prefers_what_relieves_them(
        stage1_policy: Path, tmp_path: Path, profile: str) -> None:
    runs = _runs(stage1_policy, tmp_path, profile)
    assert [r.choices[-1] for r in runs] == [PREFERENCES[profile]] * len(SEEDS), [r.choices for r in runs]


def test_the_graded_relief_signal_is_the_default_and_the_papers_binary_one_is_selectable() -> None:
    assert LearnedPolicySettings().relief_signal == "graded"
    assert LearnedPolicySettings(relief_signal="binary").relief_signal == "binary"
    with pytest.raises(ValueError):
        LearnedPolicySettings(relief_signal="hearts")


def test_the_graded_outcome_is_the_share_of_the_heart_rate_rise_taken_away(policy: MaxQPolicy) -> None:
    out = policy.relief_outcome
    assert out(True, True, 12.0, 3.0) == pytest.approx(0.75)
    assert out(True, False, 12.0, 15.0) == 0.0
    assert out(True, False, 12.0, -2.0) == 1.0
    # the heart lags a mismatch's stress: a stressed reading stands for at least the threshold rise
    assert out(True, True, 1.0, 2.5) == pytest.approx(0.5)
    assert out(False, False, 12.0, 0.0) == 0.0
    # without both readings (no sensor, no baseline yet) it is the paper's binary outcome
    assert out(True, False, None, 2.0) == 1.0 and out(True, True, 12.0, None) == 0.0


@pytest.mark.parametrize("signal", ["binary", "graded"])
def test_the_binary_signal_rewards_coming_out_of_stress_the_graded_one_the_fall_in_heart_rate(
        stage1_policy: Path, tmp_path: Path, signal: str) -> None:
    p = MaxQPolicy(LearnedPolicySettings(stage1_file=stage1_policy, relief_signal=signal), tmp_path, seed=0)
    p.load()
    p.begin_game("r", "ada", None)
    first = p.choose(Situation("round_mismatched", 2, False, "stressed", human_act="flip", robot="r",
                               arousal_rise_bpm=10.0))
    assert first is not None and first.primitive is not None
    cost = p._cost(p._active["r"])
    # no longer read stressed, but the heart rate has hardly come down
    calm = p.choose(Situation("flipped_back", 0, False, "neutral", human_act="flip_back", robot="r",
                              arousal_rise_bpm=9.0))
    family = p.person_agent("ada").family_of(first.primitive)
    full = p.settings.relief_reward
    outcome = 1.0 if signal == "binary" else 0.1
    assert calm is not None and calm.reward == pytest.approx(cost + full * outcome)
    # the relief value is the mean with the prior (the full reward) counted as one outcome
    assert p.person_agent("ada").relief_value(family) == pytest.approx((full + full * outcome) / 2)
    p.end_game("r", completed=False)


def test_the_simulated_heart_is_read_as_physio_would_read_it() -> None:
    """Baseline from the first 10 valid samples, then the rise over it, following the person's stress."""
    from common.sim import load_profile
    from services.deliberation.task.env import MemoryGameAssistEnv

    env = MemoryGameAssistEnv(reward_mode="stage2")
    env.reset(seed=1)
    heart = SimulatedHeart(env, load_profile("relieved_by_help"), seed=1)
    heart.advance(-2.0)
    assert heart.rise() is None  # the baseline is still being taken
    heart.advance(0.0)
    assert heart.rise() is not None and abs(heart.rise()) < 5.0
    env._p.stress = 0.7  # a very stressed person (45 * 0.7^2 = 22 bpm) ...
    heart.behaviour(0)
    heart.interaction_took(4.0)
    assert heart.rise() > 8.0  # ... shows within a few seconds, through the heart's lag


def test_the_help_relieved_persons_own_relief_values_rank_help_first(stage1_policy: Path, tmp_path: Path) -> None:
    settings = LearnedPolicySettings(stage1_file=stage1_policy)
    for seed in SEEDS:
        policy = new_policy(settings, tmp_path, seed)
        personalise(policy, "relieved_by_help", HANDFUL, seed)
        agent = policy.person_agent(f"relieved_by_help-{seed}")
        tried = {f: agent.relief_value(f) for f in ("Encourage", "Instruct", "Help") if agent.relief_count(f) >= 3}
        assert "Help" in tried and max(tried, key=tried.get) == "Help", (seed, tried)


def test_on_line_learning_keeps_the_help_relieved_person_out_of_stress_more(stage1_policy: Path, tmp_path: Path) -> None:
    """The outcome the preference is for: less of each game spent stressed than with stage 1 alone."""
    online = _runs(stage1_policy, tmp_path, "relieved_by_help")
    alone = _runs(stage1_policy, tmp_path, "relieved_by_help", online=False)
    late = slice(HANDFUL // 2, None)
    share_online = statistics.fmean(x for r in online for x in r.stressed_share[late])
    share_alone = statistics.fmean(x for r in alone for x in r.stressed_share[late])
    assert share_online < share_alone - 0.03, (share_online, share_alone)


def test_stage_2_explores_which_family_only_unless_told_to_explore_lower_levels() -> None:
    from services.deliberation.learned import stage2_hparams

    root_only = stage2_hparams(LearnedPolicySettings())
    assert [e.start for e in root_only.epsilon_by_level] == [0.3, 0.0, 0.0, 0.0]
    three = stage2_hparams(LearnedPolicySettings(explore_levels=3, explore_epsilon=0.2))
    assert [e.start for e in three.epsilon_by_level] == [0.2, 0.2, 0.2, 0.0]
    with pytest.raises(ValueError):
        LearnedPolicySettings(explore_levels=4)


def test_personalising_costs_few_undesired_actions(stage1_policy: Path, tmp_path: Path) -> None:
    """Exploring when stressed tries other behaviour families; it must not turn the game into noise.

    Exploring the 1st and 2nd levels too (a random behaviour and line within the family) made
    about 5.5 undesired actions a game against stage 1's 2.3; every family at the Root about 3;
    only the families within the exploration margin about as many as stage 1.
    """
    for profile in ("relieved_by_help", "relieved_by_instruction"):
        online = _runs(stage1_policy, tmp_path, profile)
        alone = _runs(stage1_policy, tmp_path, profile, online=False)
        late = slice(HANDFUL // 2, None)
        wrong_online = statistics.fmean(x for r in online for x in r.undesired[late])
        wrong_alone = statistics.fmean(x for r in alone for x in r.undesired[late])
        assert wrong_online < wrong_alone + 0.75, (profile, wrong_online, wrong_alone)


def test_exploring_skips_the_families_the_persons_values_put_far_below_the_best(policy: MaxQPolicy) -> None:
    agent = policy.person_agent("ida")
    obs = parse_state(PROBE)  # a stressed mismatch: Celebrate is valued about 20 below the others
    root = agent.graph.root
    families = list(agent.graph.tasks[root].children)
    values = {f: agent.q(root, obs, f, inside=True) for f in families}
    best = max(values.values())
    pool = agent.exploration_children(root, obs, families)
    assert pool == [f for f in families if values[f] >= best - 10.0]
    assert "Celebrate" not in pool and len(pool) >= 2
    assert agent.exploration_children("Help", obs, ["a", "b"]) == ["a", "b"]  # below the Root: all
    agent.explore_margin = None
    assert agent.exploration_children(root, obs, families) == families


def test_a_persons_values_are_their_own_and_survive_a_reload(stage1_policy: Path, tmp_path: Path) -> None:
    settings = LearnedPolicySettings(stage1_file=stage1_policy)
    policy = new_policy(settings, tmp_path, seed=7)
    before = policy.explain(policy.person_agent(None), PROBE)["values"]
    updates: list[Update] = []
    original = policy._updates

    def recording(person):
        out = original(person)
        updates.extend(out)
        return out

    policy._updates = recording
    personalise(policy, "relieved_by_help", 3, seed=7)
    user = "relieved_by_help-7"
    assert {u.table for u in updates} >= {"v", "c", RELIEF_TABLE, RELIEF_COUNT_TABLE}
    # the shared stage-1 policy is untouched: each person's values are their own
    assert policy.explain(policy.person_agent(None), PROBE)["values"] == before
    latest = {(u.table, u.node, u.key, u.child): u for u in updates}
    entries = [Entry(u.table, u.node, u.key, u.child, u.value) for u in latest.values()]
    fresh = new_policy(settings, tmp_path, seed=7)
    again = fresh.person_agent(user, entries)
    live = policy.person_agent(user)
    assert dict(again.relief) == dict(live.relief) and dict(again.relief_n) == dict(live.relief_n)
    assert fresh.explain(again, PROBE, user)["values"] == policy.explain(live, PROBE, user)["values"]


def test_every_learning_step_hands_back_its_updates_for_committing(policy: MaxQPolicy) -> None:
    policy.begin_game("r", "ivy", None)
    s1 = Situation("start", 0, False, "neutral", robot="r")
    s2 = Situation("round_mismatched", 2, False, "stressed", human_act="flip", robot="r")
    first = policy.choose(s1)
    second = policy.choose(s2)
    assert first is not None and first.updates == () and first.primitive
    assert second is not None and second.reward is not None and len(second.updates) >= 1
    assert all(u.table in ("v", "c", "ci") for u in second.updates)
    policy.end_game("r", completed=False)


def test_a_described_state_is_parsed_or_refused_by_name() -> None:
    assert parse_state({}) == (14, 0, 0, 0, 0, 2)
    with pytest.raises(ValueError, match="face_up"):
        parse_state({"face_up": 3})
    with pytest.raises(ValueError, match="user_state"):
        parse_state({"user_state": "grumpy"})
    with pytest.raises(ValueError, match="unknown state variables"):
        parse_state({"mood": 1})
    assert parse_state({"last_robot": "celebrate_match", "human_act": "flip", "face_up": 2, "match": 1,
                        "answer_known": 1, "user_state": "stressed"}) == (0, 1, 2, 1, 1, 3)
    for name, bad in (("face_up", True), ("match", 1.0), ("answer_known", -1), ("human_act", 1),
                      ("last_robot", ["start"]), ("user_state", None)):
        with pytest.raises(ValueError, match=name):
            parse_state({name: bad})


def test_stage_2_discounts_each_interaction_by_the_world_time_it_took(policy: MaxQPolicy, monkeypatch) -> None:
    # Stage 1 learned with the interactions' real durations (gamma per second); a live update
    # that took every interaction as 1 s pushed the person's values to another fixed point.
    from services.deliberation.maxq.maxq import MaxQController

    seen: list[float] = []
    observe = MaxQController.observe

    def spy(self, reward, next_obs, terminated, truncated, duration=1.0):
        seen.append(duration)
        return observe(self, reward, next_obs, terminated, truncated, duration)
    monkeypatch.setattr(MaxQController, "observe", spy)
    policy.begin_game("r", "ida", None)
    for t in (0.0, 7.5, 35.5):
        policy.choose(Situation("idle", 0, False, "neutral", robot="r", human_act="idle", world_s=t))
    assert seen == [7.5, 28.0]
