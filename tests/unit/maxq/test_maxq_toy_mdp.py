"""On a hand-checkable hierarchical MDP, MAXQ-Q and flat Q reach the known optimal policy."""

from __future__ import annotations

import itertools

import pytest
from gymnasium.utils.env_checker import check_env

from services.deliberation.maxq import (
    ExecutionMode,
    FlatQAgent,
    FlatQHParams,
    MaxQAgent,
    MaxQHParams,
    Primitive,
    Schedule,
    ScheduleUnit,
    Task,
    TaskGraph,
)
from services.deliberation.maxq.toy_envs import (
    FetchCorridorEnv,
    fetch_optimal_action,
    fetch_optimal_return,
    fetch_task_graph,
)

LENGTH = 5
EPISODES = 300
SEED = 3
DECAY = Schedule.exponential(1.0, 0.0, 0.97)
MAXQ_HP = MaxQHParams(gamma=1.0, alpha=Schedule.constant(0.5), epsilon_by_level=(DECAY,))
FLAT_HP = FlatQHParams(gamma=1.0, alpha=Schedule.constant(0.5), epsilon=DECAY)
STATES = list(itertools.product(range(LENGTH), (0, 1), range(3)))


def train(agent, env, episodes: int = EPISODES, seed: int = SEED) -> None:
    for episode in range(episodes):
        agent.train_episode(env, seed=seed if episode == 0 else None)


def maxq(abstract: bool = True, seed: int = SEED) -> MaxQAgent:
    agent = MaxQAgent(fetch_task_graph(LENGTH, abstract=abstract), MAXQ_HP, seed)
    train(agent, FetchCorridorEnv(LENGTH), seed=seed)
    return agent


def test_toy_envs_pass_the_gymnasium_checker() -> None:
    check_env(FetchCorridorEnv(LENGTH), skip_render_check=True)
    check_env(FetchCorridorEnv(LENGTH, dict_obs=True), skip_render_check=True)


def test_maxq_and_flat_q_both_learn_the_optimal_policy() -> None:
    agent = maxq()
    flat = FlatQAgent.for_env(FetchCorridorEnv(LENGTH), FLAT_HP, SEED)
    train(flat, FetchCorridorEnv(LENGTH))
    for state in STATES:
        assert agent.greedy_action(state) == fetch_optimal_action(state, LENGTH), state
        assert flat.greedy_action(state) == fetch_optimal_action(state, LENGTH), state
    env = FetchCorridorEnv(LENGTH)
    for i in range(10):
        start, _ = env.reset(seed=100 + i)
        best = fetch_optimal_return(start, LENGTH)
        for mode in ExecutionMode:
            assert agent.run_episode(env, mode=mode, seed=100 + i).episode_return == best
        assert flat.run_episode(env, seed=100 + i).episode_return == best
    assert agent.value("Root", (0, 0, 0)) == pytest.approx(fetch_optimal_return((0, 0, 0), LENGTH))


def test_state_abstraction_stores_fewer_entries_and_learns_the_same_policy() -> None:
    abstracted, full = maxq(abstract=True), maxq(abstract=False)
    assert abstracted.table_entries() * 4 < full.table_entries()
    assert [abstracted.greedy_action(s) for s in STATES] == [full.greedy_action(s) for s in STATES]
    # Abstracted completion keys hold at most the position: never the irrelevant colour.
    assert all(len(key[1]) <= 1 for key in abstracted.tables.c)


def test_the_same_seed_gives_identical_tables_and_another_seed_does_not() -> None:
    first, second, other = maxq(seed=11), maxq(seed=11), maxq(seed=12)
    assert first.tables == second.tables and first.visits == second.visits
    assert first.tables != other.tables
    flats = [FlatQAgent(4, FLAT_HP, seed) for seed in (11, 11)]
    for flat in flats:
        train(flat, FetchCorridorEnv(LENGTH), seed=11)
    assert flats[0].q_table == flats[1].q_table


def test_dict_observations_are_canonicalised_into_table_keys() -> None:
    env = FetchCorridorEnv(LENGTH, dict_obs=True)
    agent = MaxQAgent(fetch_task_graph(LENGTH, abstract=False), MAXQ_HP, SEED)
    train(agent, env, episodes=50)
    keys = {key[1] for key in agent.tables.c}
    assert all(isinstance(k, tuple) and k[0][0] == "carrying" for k in keys)
    flat = FlatQAgent.for_env(env, FLAT_HP, SEED)
    train(flat, env, episodes=50)
    assert flat.table_entries() > 0


def four_level_graph() -> TaskGraph:
    return TaskGraph(
        "Root",
        [
            Task("Root", ("L1",), lambda s: False),
            Task("L1", ("L2",), lambda s: False),
            Task("L2", ("L3",), lambda s: False),
            Task("L3", ("Go", "Stay"), lambda s: False),
        ],
        [Primitive("Go", 0), Primitive("Stay", 1)],
    )


def test_default_exploration_is_one_down_to_level_two_and_greedy_at_level_three() -> None:
    agent = MaxQAgent(four_level_graph())
    assert [agent.epsilon(t) for t in ("Root", "L1", "L2", "L3")] == [1.0, 1.0, 1.0, 0.0]
    per_visit = Schedule.exponential(1.0, 0.0, 0.5, ScheduleUnit.VISIT)
    tuned = MaxQAgent(four_level_graph(), MaxQHParams(epsilon_by_task=(("L1", per_visit),)))
    assert tuned.epsilon("L1") == 1.0
    with pytest.raises(ValueError, match="unknown tasks \\['Nope'\\]"):
        MaxQAgent(four_level_graph(), MaxQHParams(epsilon_by_task=(("Nope", per_visit),)))


def test_an_exploratory_choice_draws_only_from_the_children_a_subclass_allows() -> None:
    allowed: dict[str, list[str]] = {}

    class Narrow(MaxQAgent):
        def exploration_children(self, task, state, children):
            allowed[task] = list(children)
            return children[-1:]  # only the last applicable child

    always = MaxQHParams(epsilon_by_level=(Schedule.constant(1.0),))
    agent = Narrow(fetch_task_graph(LENGTH), always, SEED)
    controller = agent.start((0, 0, 1), learn=False, explore=True)
    controller.act()
    stack = controller.call_stack
    for parent, child in zip(stack, stack[1:]):
        assert child == allowed[parent][-1]
    # the base class draws from every applicable child
    assert MaxQAgent(fetch_task_graph(LENGTH)).exploration_children("Root", (0, 0, 1), ["a", "b"]) == ["a", "b"]


def test_epsilon_decays_per_episode_or_per_visit() -> None:
    env = FetchCorridorEnv(LENGTH)
    per_visit = Schedule.exponential(1.0, 0.0, 0.5, ScheduleUnit.VISIT)
    hparams = MaxQHParams(
        epsilon_by_level=(Schedule.exponential(1.0, 0.0, 0.9),),
        epsilon_by_task=(("GoHome", per_visit),),
    )
    agent = MaxQAgent(fetch_task_graph(LENGTH), hparams, SEED)
    agent.train_episode(env, seed=SEED)
    agent.train_episode(env)
    assert agent.episodes_trained == 2
    assert agent.epsilon("Root") == pytest.approx(0.9**2)
    assert agent.visits["GoHome"] >= 2
    assert agent.epsilon("GoHome") == pytest.approx(0.5 ** agent.visits["GoHome"])


def test_the_step_driven_controller_exposes_the_call_stack() -> None:
    agent = maxq()
    controller = agent.start((0, 0, 1))
    action = controller.act()
    assert controller.call_stack == ("Root", "Fetch", "GoToItem", "Right")
    with pytest.raises(RuntimeError, match="observe"):
        controller.act()
    controller.observe(-1.0, (1, 0, 1), False, False)
    assert action == 1 and not controller.done
    with pytest.raises(ValueError, match="hierarchical-greedy execution is for evaluation only"):
        agent.start((0, 0, 1), mode="hierarchical_greedy", learn=True)


def test_a_copy_of_the_controller_goes_on_as_the_original_would_and_leaves_it_alone() -> None:
    agent = maxq()
    controller = agent.start((0, 0, 1), learn=False, explore=False)
    controller.act()
    twin = controller.copy()
    controller.observe(-1.0, (1, 0, 1), False, False)  # the original moves on...
    controller.act()
    assert twin.awaiting_outcome and twin.state == (0, 0, 1)  # ...the copy is where it was
    assert twin.call_stack == ("Root", "Fetch", "GoToItem", "Right")
    twin.observe(-1.0, (1, 0, 1), False, False)  # and from there does what the original did
    assert twin.act() is not None and twin.call_stack == controller.call_stack
