"""Flat (non-hierarchical) tabular Q-learning: the baseline MAXQ is compared against.

It is given the same machinery as :class:`~.maxq.MaxQAgent` so that comparisons are fair:
the same :class:`~.schedules.Schedule` family for epsilon (starting at 1) and alpha, the
same ordered tie-breaking (lowest action first), the same SMDP discounting
(``gamma**duration`` per transition, from ``info["duration"]``), the same dict tables that
store only visited entries, and the same episode and persistence interfaces.

Update (SMDP Q-learning)::

    Q(s, a) <- (1 - alpha) Q(s, a) + alpha * (r + gamma**d * max_a' Q(s', a'))

with no bootstrap when the environment terminates; a truncation still bootstraps.
"""

from __future__ import annotations

import hashlib
import json
import math
from collections.abc import Callable, Hashable
from dataclasses import dataclass
from typing import Any

import gymnasium as gym
import numpy as np

from services.deliberation.maxq.episode import (
    DEFAULT_DURATION,
    EpisodeStats,
    ReturnTracker,
    check_discrete_actions,
    run_controller,
)
from services.deliberation.maxq.graph import IDENTITY_ABSTRACTION_ID
from services.deliberation.maxq.schedules import Schedule, ScheduleUnit
from services.deliberation.maxq.states import StateKey, canonical_state

__all__ = ["ALGORITHM", "FLAT_SPEC_SCHEMA", "FlatQAgent", "FlatQController", "FlatQHParams"]

ALGORITHM = "flat-q"
"""Algorithm label written into saved tables."""

FLAT_SPEC_SCHEMA = "brian.maxq.flat-q-spec/2"
"""Label of the structure hashed by :meth:`FlatQAgent.graph_hash`."""

# A visit of the flat learner is one decision; this is the single node name it counts under.
_DECISIONS = "decisions"


@dataclass(frozen=True)
class FlatQHParams:
    """Hyper-parameters of :class:`FlatQAgent` (CleanRL ``Args`` style)."""

    gamma: float = 1.0
    """Discount per unit of SMDP duration; a transition of duration d discounts by gamma**d."""
    alpha: Schedule = Schedule.constant(0.5)
    """Learning rate; counted per training episode or per decision."""
    epsilon: Schedule = Schedule.exponential(start=1.0, end=0.0, decay=0.98)
    """Exploration schedule (the same family MAXQ uses); starts at 1 by default."""
    initial_value: float = 0.0
    """Value read for a ``Q`` entry that has never been updated."""
    max_episode_steps: int | None = None
    """Cap on steps per episode (treated as truncation); ``None`` relies on the env."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not math.isfinite(self.initial_value):
            raise ValueError(f"initial_value must be finite, got {self.initial_value}")
        if self.max_episode_steps is not None and self.max_episode_steps <= 0:
            raise ValueError(f"max_episode_steps must be positive, got {self.max_episode_steps}")

    def to_dict(self) -> dict[str, Any]:
        """Returns a JSON-ready description of these hyper-parameters."""
        return {
            "gamma": self.gamma,
            "alpha": self.alpha.to_dict(),
            "epsilon": self.epsilon.to_dict(),
            "initial_value": self.initial_value,
            "max_episode_steps": self.max_episode_steps,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> FlatQHParams:
        """Rebuilds hyper-parameters from :meth:`to_dict` output.

        Args:
            data: The mapping written by :meth:`to_dict`.
        """
        return cls(
            gamma=float(data["gamma"]),
            alpha=Schedule.from_dict(data["alpha"]),
            epsilon=Schedule.from_dict(data["epsilon"]),
            initial_value=float(data["initial_value"]),
            max_episode_steps=data["max_episode_steps"],
        )


class FlatQAgent:
    """Tabular Q-learning over the environment's (canonicalised) observations.

    Args:
        n_actions: Number of environment actions (``Discrete(n_actions, start=action_start)``).
        hparams: Hyper-parameters.
        seed: Seed of the agent's ``numpy.random.Generator``; ``None`` draws fresh entropy
            and records it in :attr:`seed`.
        action_start: The action space's ``start``.
        state_key: Maps an observation to its table key (canonicalised afterwards); the
            identity by default, as flat Q-learning has no abstraction.
        state_key_id: Version label of ``state_key``; part of :meth:`graph_hash`.
        observation_id: What the observations are (:meth:`observation_label` of the
            environment; :meth:`for_env` sets it); part of :meth:`graph_hash`, so tables of
            another environment or observation layout are refused on loading.

    Raises:
        ValueError: If ``n_actions`` is not positive, or a custom ``state_key`` keeps the
            identity label.
    """

    def __init__(
        self,
        n_actions: int,
        hparams: FlatQHParams | None = None,
        seed: int | None = 0,
        *,
        action_start: int = 0,
        state_key: Callable[[Any], Hashable] = canonical_state,
        state_key_id: str = IDENTITY_ABSTRACTION_ID,
        observation_id: str = "",
    ) -> None:
        if n_actions <= 0:
            raise ValueError(f"n_actions must be positive, got {n_actions}")
        if state_key is not canonical_state and state_key_id == IDENTITY_ABSTRACTION_ID:
            raise ValueError("a custom state_key needs its own state_key_id")
        self._actions = tuple(range(action_start, action_start + n_actions))
        self._hparams = hparams if hparams is not None else FlatQHParams()
        self._seed = int(np.random.SeedSequence().entropy) if seed is None else int(seed)
        self._rng = np.random.default_rng(self._seed)
        self._state_key = state_key
        self._state_key_id = state_key_id
        self._observation_id = observation_id
        self._q: dict[tuple[StateKey, int], float] = {}
        self._episodes = 0
        self._decisions = 0

    @classmethod
    def for_env(
        cls,
        env: gym.Env,
        hparams: FlatQHParams | None = None,
        seed: int | None = 0,
        **kwargs: Any,
    ) -> FlatQAgent:
        """Builds an agent sized to ``env``'s ``Discrete`` action space.

        Args:
            env: The environment.
            hparams: Hyper-parameters.
            seed: Seed of the agent's random generator.
            **kwargs: Passed to the constructor (``state_key``, ``state_key_id``).
        """
        check_discrete_actions(env)
        space = env.action_space
        kwargs.setdefault("observation_id", cls.observation_label(env))
        return cls(int(space.n), hparams, seed, action_start=int(space.start), **kwargs)

    @staticmethod
    def observation_label(env: gym.Env) -> str:
        """The environment's class and observation space, as :meth:`graph_hash` records them."""
        return f"{type(env.unwrapped).__name__}:{env.observation_space!r}"

    # -- properties ----------------------------------------------------------------------------

    @property
    def hparams(self) -> FlatQHParams:
        """The hyper-parameters."""
        return self._hparams

    @property
    def seed(self) -> int:
        """The seed of the agent's random generator."""
        return self._seed

    @property
    def rng(self) -> np.random.Generator:
        """The agent's random generator."""
        return self._rng

    @property
    def actions(self) -> tuple[int, ...]:
        """The environment actions, in tie-breaking order."""
        return self._actions

    @property
    def q_table(self) -> dict[tuple[StateKey, int], float]:
        """The learned ``Q`` values keyed by ``(state_key, action)`` (live, mutable)."""
        return self._q

    @property
    def episodes_trained(self) -> int:
        """Number of completed learning episodes."""
        return self._episodes

    @property
    def visits(self) -> dict[str, int]:
        """Learning-time decision count (the flat learner's only visit counter)."""
        return {_DECISIONS: self._decisions}

    def describe(self) -> dict[str, Any]:
        """Returns the JSON-ready structure that :meth:`graph_hash` hashes."""
        return {
            "schema": FLAT_SPEC_SCHEMA,
            "actions": list(self._actions),
            "state_key_id": self._state_key_id,
            "observation_id": self._observation_id,
        }

    def graph_hash(self) -> str:
        """Returns the hash of the learner's structure (actions, state-key and observation labels).

        Plays the role of the task-graph hash when saving and loading tables.
        """
        encoded = json.dumps(self.describe(), sort_keys=True, separators=(",", ":")).encode()
        return hashlib.sha256(encoded).hexdigest()

    def restore(
        self,
        q_table: dict[tuple[StateKey, int], float],
        episodes_trained: int,
        visits: dict[str, int],
        rng_state: dict[str, Any] | None = None,
    ) -> None:
        """Replaces the learned state, e.g. with a table read from disk.

        Args:
            q_table: The ``Q`` table to adopt.
            episodes_trained: The episode counter.
            visits: The visit counters (as in :attr:`visits`).
            rng_state: A ``bit_generator.state`` to resume the random stream exactly.
        """
        self._q = q_table
        self._episodes = int(episodes_trained)
        self._decisions = int(visits.get(_DECISIONS, 0))
        if rng_state is not None:
            self._rng.bit_generator.state = rng_state

    # -- values ------------------------------------------------------------------------------

    def key(self, state: Any) -> StateKey:
        """Returns the table key of an observation.

        Args:
            state: An environment observation.
        """
        return canonical_state(self._state_key(state))

    def q(self, state: Any, action: int) -> float:
        """Returns ``Q(s, a)``.

        Args:
            state: An environment observation.
            action: An environment action.
        """
        return self._q.get((self.key(state), action), self._hparams.initial_value)

    def value(self, state: Any) -> float:
        """Returns ``max_a Q(s, a)``.

        Args:
            state: An environment observation.
        """
        key = self.key(state)
        return max(self._q.get((key, a), self._hparams.initial_value) for a in self._actions)

    def greedy_action(self, state: Any) -> int:
        """Returns the greedy action in ``state`` (ties: lowest action).

        Args:
            state: An environment observation.
        """
        return self._greedy(self.key(state))

    def _greedy(self, key: StateKey) -> int:
        initial = self._hparams.initial_value
        best_action = self._actions[0]
        best = self._q.get((key, best_action), initial)
        for action in self._actions[1:]:
            value = self._q.get((key, action), initial)
            if value > best:
                best, best_action = value, action
        return best_action

    def _counter(self, schedule: Schedule) -> int:
        return self._decisions if schedule.unit is ScheduleUnit.VISIT else self._episodes

    def epsilon(self) -> float:
        """Returns the current exploration rate."""
        return self._hparams.epsilon.value(self._counter(self._hparams.epsilon))

    def alpha(self) -> float:
        """Returns the current learning rate."""
        return self._hparams.alpha.value(self._counter(self._hparams.alpha))

    def table_entries(self) -> int:
        """Returns the number of stored ``Q`` values."""
        return len(self._q)

    # -- learning ------------------------------------------------------------------------------

    def _choose(self, key: StateKey, explore: bool) -> int:
        if explore:
            epsilon = self.epsilon()
            if epsilon > 0.0 and self._rng.random() < epsilon:
                return self._actions[int(self._rng.integers(len(self._actions)))]
        return self._greedy(key)

    def _update(
        self,
        key: StateKey,
        action: int,
        reward: float,
        next_key: StateKey,
        terminated: bool,
        duration: float,
    ) -> None:
        initial = self._hparams.initial_value
        if terminated:
            target = reward
        else:
            best_next = max(self._q.get((next_key, a), initial) for a in self._actions)
            target = reward + self._hparams.gamma**duration * best_next
        alpha = self.alpha()
        old = self._q.get((key, action), initial)
        self._q[(key, action)] = (1.0 - alpha) * old + alpha * target

    # -- episodes ------------------------------------------------------------------------------

    def start(self, obs: Any, *, learn: bool = False, explore: bool | None = None) -> FlatQController:
        """Starts a step-driven episode in ``obs``.

        Args:
            obs: The first observation.
            learn: Update the table; the episode counter advances when it ends.
            explore: Use epsilon-greedy choices; defaults to ``learn``.
        """
        return FlatQController(self, obs, learn=learn, explore=learn if explore is None else explore)

    def run_episode(
        self,
        env: gym.Env,
        *,
        mode: str = "flat",
        learn: bool = False,
        explore: bool | None = None,
        seed: int | None = None,
        options: dict[str, Any] | None = None,
    ) -> EpisodeStats:
        """Runs one episode of ``env``.

        Args:
            env: A Gymnasium env with a ``Discrete`` action space.
            mode: Accepted for interface parity with MAXQ; flat Q has one execution mode,
                so any value is treated the same.
            learn: Update the table.
            explore: Use epsilon-greedy choices; defaults to ``learn``.
            seed: Passed to ``env.reset``.
            options: Passed to ``env.reset``.
        """
        del mode
        check_discrete_actions(env, set(self._actions))
        return run_controller(
            env,
            lambda obs: self.start(obs, learn=learn, explore=explore),
            seed=seed,
            options=options,
        )

    def train_episode(
        self,
        env: gym.Env,
        *,
        seed: int | None = None,
        options: dict[str, Any] | None = None,
    ) -> EpisodeStats:
        """Runs one learning, exploring episode of ``env``.

        Args:
            env: A Gymnasium env with a ``Discrete`` action space.
            seed: Passed to ``env.reset``.
            options: Passed to ``env.reset``.
        """
        return self.run_episode(env, learn=True, explore=True, seed=seed, options=options)


class FlatQController:
    """One episode of a :class:`FlatQAgent`, driven one step at a time.

    Args:
        agent: The agent.
        obs: The first observation.
        learn: Update the agent's table.
        explore: Use epsilon-greedy choices.
    """

    def __init__(self, agent: FlatQAgent, obs: Any, *, learn: bool, explore: bool) -> None:
        self._agent = agent
        self._learn = learn
        self._explore = explore
        self._key = agent.key(obs)
        self._pending: int | None = None
        self._done = False
        self._tracker = ReturnTracker(agent.hparams.gamma)

    @property
    def done(self) -> bool:
        """Whether the episode is over."""
        return self._done

    def act(self) -> int:
        """Chooses and returns the next environment action.

        Raises:
            RuntimeError: If the episode is over or the last action was not observed.
        """
        if self._done:
            raise RuntimeError("the episode is over")
        if self._pending is not None:
            raise RuntimeError("observe() the outcome of the previous action before acting again")
        self._pending = self._agent._choose(self._key, self._explore)
        return self._pending

    def observe(
        self,
        reward: float,
        next_obs: Any,
        terminated: bool,
        truncated: bool,
        duration: float = DEFAULT_DURATION,
    ) -> None:
        """Feeds back the outcome of the action returned by :meth:`act`.

        Args:
            reward: The reward of the step.
            next_obs: The observation after the step.
            terminated: The env's ``terminated`` flag (no bootstrap).
            truncated: The env's ``truncated`` flag (bootstraps, then ends the episode).
            duration: The step's SMDP duration.

        Raises:
            RuntimeError: If there is no action awaiting its outcome.
        """
        action = self._pending
        if action is None:
            raise RuntimeError("observe() called without a pending action; call act() first")
        self._pending = None
        agent = self._agent
        self._tracker.add(reward, duration)
        next_key = agent.key(next_obs)
        if self._learn:
            agent._decisions += 1
            agent._update(self._key, action, reward, next_key, terminated, duration)
        self._key = next_key
        cap = agent.hparams.max_episode_steps
        truncated = truncated or (cap is not None and self._tracker.steps >= cap)
        if terminated or truncated:
            self._done = True
            self._tracker.terminated = terminated
            self._tracker.truncated = not terminated
            if self._learn:
                agent._episodes += 1

    def stats(self) -> EpisodeStats:
        """Returns the episode summary so far."""
        return self._tracker.stats()
