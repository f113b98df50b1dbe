"""SMDP discounting against known discounted values, for MAXQ-Q and flat Q alike.

With alpha = 1 and a deterministic environment every table entry equals its last target, so after
enough episodes for the values to propagate back along the chain, the learned values are the exact
discounted returns, which are computed here independently of the learners. A discount per *step*
instead of per unit of duration, a discount applied to the wrong state, or none inside a composite
child would each give other numbers.
"""

from __future__ import annotations

from typing import Any

import gymnasium as gym
import pytest
from gymnasium import spaces

from services.deliberation.maxq import (
    FlatQAgent,
    FlatQHParams,
    MaxQAgent,
    MaxQHParams,
    Primitive,
    Schedule,
    Task,
    TaskGraph,
)
from services.deliberation.maxq.toy_envs import ChainEnv

GAMMA = 0.9
REWARDS = (1.0, 2.0, 3.0, 4.0, 5.0)
DURATIONS = (2.0, 0.5, 3.0, 1.0, 4.0)
GREEDY = Schedule.constant(0.0)


def discounted_return_from(k: int, rewards: tuple[float, ...] = REWARDS,
                           durations: tuple[float, ...] = DURATIONS, gamma: float = GAMMA) -> float:
    """sum_j gamma**(time from state k to state j) * r_j: the value of state k of the chain."""
    total, elapsed = 0.0, 0.0
    for j in range(k, len(rewards)):
        total += gamma**elapsed * rewards[j]
        elapsed += durations[j]
    return total


def exact_maxq(gamma: float = GAMMA, epsilon: Schedule = GREEDY) -> MaxQHParams:
    return MaxQHParams(gamma=gamma, alpha=Schedule.constant(1.0), epsilon_by_level=(epsilon,))


def exact_flat(gamma: float = GAMMA, epsilon: Schedule = GREEDY) -> FlatQHParams:
    return FlatQHParams(gamma=gamma, alpha=Schedule.constant(1.0), epsilon=epsilon)


def two_phase_graph() -> TaskGraph:
    """Root runs First (states 0-1) then Second (states 2-4); each steps until its phase ends."""
    return TaskGraph(
        "Root",
        [
            Task("Root", ("First", "Second"), lambda s: False,
                 child_available=lambda s, c: (c == "First") == (s < 2)),
            Task("First", ("Step",), lambda s: s >= 2),
            Task("Second", ("Step",), lambda s: s >= 5),
        ],
        [Primitive("Step", 0)],
    )


def test_maxq_values_are_the_discounted_returns_with_rewards_inside_composite_children() -> None:
    env = ChainEnv(REWARDS, DURATIONS)
    agent = MaxQAgent(two_phase_graph(), exact_maxq())
    for _ in range(len(REWARDS) + 1):
        stats = agent.train_episode(env)
    for k in range(len(REWARDS)):
        assert agent.value("Root", k) == pytest.approx(discounted_return_from(k)), k
    # Inside a child: First's own completion discounts Step's later reward by the step's duration.
    assert agent.value("First", 0) == pytest.approx(1.0 + GAMMA**2 * 2.0)
    assert agent.tables.c[("First", 0, "Step")] == pytest.approx(GAMMA**2 * 2.0)
    # All-states updating: C(Root, s, First) from both states First ran in, each by its own distance to s' = 2.
    assert agent.tables.c[("Root", 0, "First")] == pytest.approx(GAMMA**2.5 * discounted_return_from(2))
    assert agent.tables.c[("Root", 1, "First")] == pytest.approx(GAMMA**0.5 * discounted_return_from(2))
    assert stats.discounted_return == pytest.approx(discounted_return_from(0))
    assert stats.episode_return == sum(REWARDS)


def test_flat_q_values_are_the_discounted_returns() -> None:
    env = ChainEnv(REWARDS, DURATIONS)
    flat = FlatQAgent(1, exact_flat())
    for _ in range(len(REWARDS) + 1):
        stats = flat.train_episode(env)
    for k in range(len(REWARDS)):
        assert flat.q(k, 0) == pytest.approx(discounted_return_from(k)), k
    assert stats.discounted_return == pytest.approx(discounted_return_from(0))


class DetourEnv(gym.Env):
    """From state 0 a short move (1 time unit) to state 1 or a long one (10 units) to state 2; then one
    more action collects 5 (from state 1) or 10 (from state 2) and ends the episode. Both routes take
    two steps, so only a discount per unit of duration prefers the short one."""

    metadata = {"render_modes": []}
    SHORT, LONG = 1.0, 10.0

    def __init__(self) -> None:
        self.action_space = spaces.Discrete(2)
        self.observation_space = spaces.Discrete(4)
        self._state = 0

    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None) -> tuple[int, dict]:
        super().reset(seed=seed)
        self._state = 0
        return 0, {}

    def step(self, action: int) -> tuple[int, float, bool, bool, dict[str, Any]]:
        if self._state == 0:
            self._state = 1 if action == 0 else 2
            return self._state, 0.0, False, False, {"duration": self.SHORT if action == 0 else self.LONG}
        reward = 5.0 if self._state == 1 else 10.0
        self._state = 3
        return 3, reward, True, False, {"duration": 1.0}


def detour_graph() -> TaskGraph:
    """Root chooses a route (a task: its move, then collecting), as a family of the memory game."""
    return TaskGraph(
        "Root",
        [
            Task("Root", ("ShortRoute", "LongRoute"), lambda s: s == 3),
            Task("ShortRoute", ("Short", "Collect"), lambda s: s == 3,
                 child_available=lambda s, c: (c == "Short") == (s == 0)),
            Task("LongRoute", ("Long", "Collect"), lambda s: s == 3,
                 child_available=lambda s, c: (c == "Long") == (s == 0)),
        ],
        [Primitive("Short", 0), Primitive("Long", 1), Primitive("Collect", 0)],
    )


@pytest.mark.parametrize(("gamma", "best"), [(1.0, "long"), (0.95, "long"), (0.9, "short")])
def test_the_discount_per_unit_of_duration_decides_the_route_for_both_learners(gamma: float, best: str) -> None:
    # short: gamma**1 * 5; long: gamma**10 * 10 (0.95: 4.75 < 5.99; 0.9: 4.5 > 3.49)
    short, long_ = gamma**DetourEnv.SHORT * 5.0, gamma**DetourEnv.LONG * 10.0
    explore = Schedule.constant(1.0)  # a random route every episode: both are tried (seeded)
    env = DetourEnv()
    agent = MaxQAgent(detour_graph(), exact_maxq(gamma, explore), seed=4)
    flat = FlatQAgent(2, exact_flat(gamma, explore), seed=4)
    for episode in range(30):
        agent.train_episode(env, seed=episode)
        flat.train_episode(env, seed=episode)
    assert agent.q("Root", 0, "ShortRoute") == pytest.approx(short)
    assert agent.q("Root", 0, "LongRoute") == pytest.approx(long_)
    assert flat.q(0, 0) == pytest.approx(short) and flat.q(0, 1) == pytest.approx(long_)
    action = 0 if best == "short" else 1
    assert agent.greedy_action(0) == flat.greedy_action(0) == action
    assert agent.run_episode(env, seed=0).episode_return == flat.run_episode(env, seed=0).episode_return \
        == (5.0 if best == "short" else 10.0)
