"""MAXQ-Q learning (Dietterich 2000) over a :class:`~.graph.TaskGraph` declared as data.

What is stored (only visited entries, in dicts keyed by task *name*):

- ``V(p, s)`` for each primitive ``p``: the expected immediate reward of ``p`` in ``s``.
- ``C(i, s, a)``, the *outside* completion: expected discounted reward for finishing task
  ``i`` after child ``a`` ends, without pseudo-reward. It is what ``i`` reports to its
  parents, and ``V(i, s) = V(a*, s) + C(i, s, a*)``.
- ``C~(i, s, a)``, the *inside* completion: the same with ``i``'s pseudo-reward added; used
  to *choose* children inside ``i``. Only tasks with a pseudo-reward get a separate ``C~``
  table; elsewhere the two coincide and one table serves both.

Keys are ``(task, abstract(s), child)`` with the per-edge abstraction of
:meth:`Task.key`, and ``(primitive, abstract(s))`` for ``V``.

Learning (NOTES.md section 9.2): after child ``a`` of task ``i`` ends in ``s'``,

    a* = argmax_{a'} C~(i, s', a') + V(a', s')
    C~(i, s_k, a) <- (1-alpha) C~(i, s_k, a) + alpha * gamma**N_k * (R~_i(s') + C~(i, s', a*) + V(a*, s'))
    C (i, s_k, a) <- (1-alpha) C (i, s_k, a) + alpha * gamma**N_k * (C(i, s', a*) + V(a*, s'))

for *every* state ``s_k`` visited while ``a`` ran (all-states updating), where ``N_k`` is the
total SMDP duration from ``s_k`` to ``s'`` (the sum of ``info["duration"]`` of the primitives
executed from ``s_k`` on; 1 per step by default). When ``i`` itself ends in ``s'`` the
bracket is ``R~_i(s')`` for ``C~`` and 0 for ``C``. ``V(a*, s')`` is evaluated by
``EvaluateMaxNode``.

Ancestor termination: after each primitive every task on the call stack has its
termination predicate checked in ``s'`` (an env ``terminated`` counts as termination for
all of them). The highest task that ended and everything below it stop; tasks below it
whose own predicate is false are *interrupted*. A task updates ``C(i, ·, a)`` only if its
child ``a`` genuinely completed (a primitive, or a task whose own predicate holds): the
parent of an interrupted child learns nothing from that child, since ``C(i, s, a)`` is
defined for ``a`` run to its own termination. An interrupted task whose child did complete
still updates, bootstrapping from ``s'``. A truncation (time limit) interrupts everything.

Execution: ``mode="recursive"`` runs the hierarchy as a call stack (each task keeps control
until it ends; recursively-optimal execution); ``mode="hierarchical_greedy"`` re-evaluates
``EvaluateMaxNode(root, s)`` before every primitive (Dietterich's non-hierarchical,
"hierarchical greedy" execution). Learning requires recursive execution.
"""

from __future__ import annotations

import copy
import itertools
import math
import operator
from collections.abc import Iterator
from dataclasses import dataclass, field
from enum import StrEnum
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
from services.deliberation.maxq.graph import Primitive, Task, TaskGraph
from services.deliberation.maxq.schedules import Schedule, ScheduleUnit
from services.deliberation.maxq.states import StateKey, canonical_state

__all__ = [
    "ALGORITHM",
    "Decomposition",
    "DecompositionStep",
    "ExecutionMode",
    "MaxQAgent",
    "MaxQController",
    "MaxQHParams",
    "MaxQTables",
    "NoApplicableChildError",
]

ALGORITHM = "maxq-q"
"""Algorithm label written into saved tables."""

_EXPLORING_EPSILON = Schedule.exponential(start=1.0, end=0.0, decay=0.98)
_GREEDY_EPSILON = Schedule.constant(0.0)


class ExecutionMode(StrEnum):
    """How the learned hierarchy is executed."""

    RECURSIVE = "recursive"
    """Call-stack execution: a task keeps control until it (or an ancestor) terminates."""
    HIERARCHICAL_GREEDY = "hierarchical_greedy"
    """Re-evaluate ``EvaluateMaxNode(root, s)`` before every primitive step."""


class NoApplicableChildError(RuntimeError):
    """A non-terminal task has no applicable child in a state (a task-graph design error)."""


@dataclass(frozen=True)
class MaxQHParams:
    """Hyper-parameters of :class:`MaxQAgent` (CleanRL ``Args`` style)."""

    gamma: float = 1.0
    """Discount per unit of SMDP duration; a primitive of duration d discounts by gamma**d."""
    alpha: Schedule = Schedule.constant(0.5)
    """Learning rate; counted per training episode or per visit of the updated node."""
    epsilon_by_level: tuple[Schedule, ...] = (
        _EXPLORING_EPSILON,
        _EXPLORING_EPSILON,
        _EXPLORING_EPSILON,
        _GREEDY_EPSILON,
    )
    """Epsilon schedule per task level (index = level; deeper levels use the last entry).
    The default follows Brian 2.0: Root, 1st and 2nd level start at 1, 3rd level is greedy.
    Exploration is ordered: greedy choices break ties by ``Task.children`` order. For the
    GLIE guarantee of Dietterich's convergence proof use ``Schedule.inverse(1, 0, tau)``;
    exponential decay is the practical default."""
    epsilon_by_task: tuple[tuple[str, Schedule], ...] = ()
    """Per-task overrides of ``epsilon_by_level``, as ``(task_name, schedule)`` pairs."""
    initial_value: float = 0.0
    """Value read for a ``V``/``C``/``C~`` entry that has never been updated."""
    all_states_update: bool = True
    """Update the parent's completion for every state visited by a child (Dietterich's
    all-states updating), not only for the state where the child started."""
    max_episode_steps: int | None = None
    """Cap on primitive steps per episode (treated as truncation); ``None`` relies on the
    environment's own time limit."""

    def __post_init__(self) -> None:
        if not 0.0 <= self.gamma <= 1.0:
            raise ValueError(f"gamma must be in [0, 1], got {self.gamma}")
        if not math.isfinite(self.initial_value):
            raise ValueError(f"initial_value must be finite, got {self.initial_value}")
        if not self.epsilon_by_level:
            raise ValueError("epsilon_by_level needs at least one schedule")
        object.__setattr__(self, "epsilon_by_level", tuple(self.epsilon_by_level))
        object.__setattr__(self, "epsilon_by_task", tuple((n, s) for n, s in self.epsilon_by_task))
        if self.max_episode_steps is not None and self.max_episode_steps <= 0:
            raise ValueError(f"max_episode_steps must be positive, got {self.max_episode_steps}")

    def epsilon_schedule(self, task: str, level: int) -> Schedule:
        """Returns the epsilon schedule of a task.

        Args:
            task: The task's name.
            level: The task's resolved level in the graph.
        """
        for name, schedule in self.epsilon_by_task:
            if name == task:
                return schedule
        return self.epsilon_by_level[min(level, len(self.epsilon_by_level) - 1)]

    def to_dict(self) -> dict[str, Any]:
        """Returns a JSON-ready description of these hyper-parameters."""
        return {
            "gamma": self.gamma,
            "alpha": self.alpha.to_dict(),
            "epsilon_by_level": [s.to_dict() for s in self.epsilon_by_level],
            "epsilon_by_task": [[n, s.to_dict()] for n, s in self.epsilon_by_task],
            "initial_value": self.initial_value,
            "all_states_update": self.all_states_update,
            "max_episode_steps": self.max_episode_steps,
        }

    @classmethod
    def from_dict(cls, data: dict[str, Any]) -> MaxQHParams:
        """Rebuilds hyper-parameters from :meth:`to_dict` output.

        Args:
            data: The mapping written by :meth:`to_dict`.
        """
        return cls(
            gamma=float(data["gamma"]),
            alpha=Schedule.from_dict(data["alpha"]),
            epsilon_by_level=tuple(Schedule.from_dict(s) for s in data["epsilon_by_level"]),
            epsilon_by_task=tuple((str(n), Schedule.from_dict(s)) for n, s in data["epsilon_by_task"]),
            initial_value=float(data["initial_value"]),
            all_states_update=bool(data["all_states_update"]),
            max_episode_steps=data["max_episode_steps"],
        )


@dataclass
class MaxQTables:
    """The learned values of a :class:`MaxQAgent`; only visited entries are stored.

    Parameters:
        v: ``V(primitive, key)`` keyed by ``(primitive_name, key)``.
        c: Outside completion ``C(task, key, child)`` keyed by ``(task, key, child)``.
        c_inside: Inside completion ``C~`` for tasks that have a pseudo-reward (same keys).
    """

    v: dict[tuple[str, StateKey], float] = field(default_factory=dict)
    c: dict[tuple[str, StateKey, str], float] = field(default_factory=dict)
    c_inside: dict[tuple[str, StateKey, str], float] = field(default_factory=dict)

    def entries(self) -> int:
        """Returns the number of stored values in all tables."""
        return len(self.v) + len(self.c) + len(self.c_inside)


@dataclass(frozen=True)
class DecompositionStep:
    """One edge of the greedy path in a value decomposition.

    Parameters:
        task: The composite task.
        child: The child it chooses greedily (by ``C~ + V``).
        key: The abstracted state key of the completion entry.
        completion: Outside completion ``C(task, s, child)`` (the reported term).
        completion_inside: Inside completion ``C~(task, s, child)`` (used to choose).
    """

    task: str
    child: str
    key: StateKey
    completion: float
    completion_inside: float


@dataclass(frozen=True)
class Decomposition:
    """``V(task, s) = V(primitive, s) + sum of C along the greedy path``.

    Parameters:
        state: The decomposed observation.
        steps: The path's edges, from the decomposed task down to the primitive's parent.
        primitive: The primitive at the leaf of the path.
        primitive_value: ``V(primitive, s)``.
        total: ``primitive_value + sum(step.completion for step in steps)``.
    """

    state: Any
    steps: tuple[DecompositionStep, ...]
    primitive: str
    primitive_value: float
    total: float

    @property
    def path(self) -> tuple[str, ...]:
        """Node names from the decomposed task down to the primitive."""
        return tuple(step.task for step in self.steps) + (self.primitive,)


# EvaluateMaxNode result: (value, leaf primitive, greedy child).
_Evaluation = tuple[float, str, str]
_PATH = object()  # marks a memoised greedy path (MaxQAgent.choice), apart from memoised values


@dataclass
class _Frame:
    task: Task
    child: str | None = None
    # (state, duration) of every primitive executed since ``child`` started.
    trace: list[tuple[Any, float]] = field(default_factory=list)


_SERIALS = itertools.count(1)


def _no_items(state: Any) -> tuple:
    return ()


def _reader(reads: tuple[Any, ...]) -> Any:
    """A function of the state giving what ``reads`` names (items, then features) as one key."""
    items = [r for r in reads if not callable(r)]
    features = [r for r in reads if callable(r)]
    if not reads:
        return _no_items
    if not features:
        return operator.itemgetter(*items)
    get = operator.itemgetter(*items) if items else _no_items
    if len(items) == 1:
        return lambda s: (get(s), *[f(s) for f in features])
    return lambda s: (*get(s), *[f(s) for f in features])


class MaxQAgent:
    """A MAXQ-Q learner over a task graph, for any env with a ``Discrete`` action space.

    The task graph's predicates and abstractions receive the environment's observations as
    they are (ints, tuples, dicts...); table keys are canonicalised (see
    :func:`~.states.canonical_state`).

    Args:
        graph: The task graph.
        hparams: Hyper-parameters.
        seed: Seed of the agent's ``numpy.random.Generator`` (exploration). ``None`` draws
            fresh entropy and records it in :attr:`seed`, so every run can be replayed.

    Raises:
        ValueError: If ``hparams.epsilon_by_task`` names a task not in the graph.
    """

    def __init__(self, graph: TaskGraph, hparams: MaxQHParams | None = None, seed: int | None = 0) -> None:
        self._graph = graph
        self._hparams = hparams if hparams is not None else MaxQHParams()
        unknown = sorted({n for n, _ in self._hparams.epsilon_by_task} - set(graph.tasks))
        if unknown:
            raise ValueError(
                f"epsilon_by_task names unknown tasks {unknown}; tasks are {sorted(graph.tasks)}"
            )
        self._seed = int(np.random.SeedSequence().entropy) if seed is None else int(seed)
        self.serial = next(_SERIALS)  # this agent's number in the process: unlike id(), never reused
        self._rng = np.random.default_rng(self._seed)
        self._tables = MaxQTables()
        self._episodes = 0
        self._visits: dict[str, int] = {}
        self._epsilon_schedules = {
            name: self._hparams.epsilon_schedule(name, graph.level(name)) for name in graph.tasks
        }
        # Per task: its children with their termination predicates and abstractions bound, and
        # whether C~ is plain C there (no pseudo-reward, no choice bonus; a subclass that
        # overrides _c_inside itself gets the general path everywhere).
        self._inside_is_outside = inside_is_outside = type(self)._c_inside is MaxQAgent._c_inside
        self._bonus_tasks = bonus_tasks = frozenset(self.choice_bonus_tasks)
        self._plans: dict[str, tuple[Task, tuple[tuple[str, Any, Any], ...], Any, bool]] = {
            name: (
                task,
                tuple((child, graph.tasks[child].is_terminal if child in graph.tasks else None,
                       task.child_abstract.get(child, task.abstract)) for child in task.children),
                task.child_available,
                inside_is_outside and task.pseudo_reward is None and name not in bonus_tasks,
            )
            for name, task in graph.tasks.items()
        }
        # Tasks whose value may be memoised by the observation items their subtree reads
        # (explain's memo): declared reads, and nothing below them that steers a choice with
        # anything but the tables (a choice bonus, or an overridden _c_inside).
        self._memo_items: dict[str, Any] = {}
        if inside_is_outside:
            steered: set[str] = set()
            for name in reversed(graph.task_order):  # children first
                task = graph.tasks[name]
                if name in bonus_tasks or any(c in steered for c in task.children):
                    steered.add(name)
                    continue
                reads = graph.subtree_reads(name)
                if reads is not None:
                    self._memo_items[name] = _reader(reads)

    # -- properties ----------------------------------------------------------------------------

    @property
    def graph(self) -> TaskGraph:
        """The task graph."""
        return self._graph

    @property
    def hparams(self) -> MaxQHParams:
        """The hyper-parameters."""
        return self._hparams

    @property
    def seed(self) -> int:
        """The seed of the agent's random generator."""
        return self._seed

    @property
    def rng(self) -> np.random.Generator:
        """The agent's random generator (exploration draws)."""
        return self._rng

    @property
    def tables(self) -> MaxQTables:
        """The learned tables (live, mutable)."""
        return self._tables

    @property
    def episodes_trained(self) -> int:
        """Number of completed learning episodes."""
        return self._episodes

    @property
    def visits(self) -> dict[str, int]:
        """Learning-time visit counts per node (tasks entered, primitives executed); a copy."""
        return dict(self._visits)

    def graph_hash(self) -> str:
        """Returns the task graph's hash (recorded in saved tables)."""
        return self._graph.graph_hash()

    def restore(
        self,
        tables: MaxQTables,
        episodes_trained: int,
        visits: dict[str, int],
        rng_state: dict[str, Any] | None = None,
    ) -> None:
        """Replaces the learned state, e.g. with tables read from disk.

        Args:
            tables: The tables to adopt.
            episodes_trained: The episode counter (drives episode-unit schedules).
            visits: The visit counters (drive visit-unit schedules).
            rng_state: A ``bit_generator.state`` to resume the random stream exactly.
        """
        self._tables = tables
        self._episodes = int(episodes_trained)
        self._visits = {str(k): int(v) for k, v in visits.items()}
        if rng_state is not None:
            self._rng.bit_generator.state = rng_state

    # -- schedules -----------------------------------------------------------------------------

    def _counter(self, schedule: Schedule, node: str) -> int:
        if schedule.unit is ScheduleUnit.VISIT:
            return self._visits.get(node, 0)
        return self._episodes

    def epsilon(self, task: str) -> float:
        """Returns the current exploration rate of ``task``.

        Args:
            task: A task name.
        """
        schedule = self._epsilon_schedules[task]
        return schedule.value(self._counter(schedule, task))

    def alpha(self, node: str) -> float:
        """Returns the current learning rate for updates of ``node``'s table.

        Args:
            node: A task or primitive name.
        """
        return self._hparams.alpha.value(self._counter(self._hparams.alpha, node))

    # -- value functions ---------------------------------------------------------------------

    def _v_primitive(self, primitive: Primitive, state: Any) -> float:
        return self._tables.v.get((primitive.name, primitive.key(state)), self._hparams.initial_value)

    def _c_outside(self, task: Task, state: Any, child: str) -> float:
        return self._tables.c.get((task.name, task.key(child, state), child), self._hparams.initial_value)

    def _c_inside(self, task: Task, state: Any, child: str) -> float:
        if task.pseudo_reward is None:
            value = self._c_outside(task, state, child)
        else:
            value = self._tables.c_inside.get((task.name, task.key(child, state), child), self._hparams.initial_value)
        if task.name in self._bonus_tasks:
            value += self.choice_bonus(task.name, state, child)
        return value

    # -- extension point -----------------------------------------------------------------------

    def exploration_children(self, task: str, state: Any, children: list[str]) -> list[str]:
        """The children an exploratory choice of ``task`` in ``state`` draws from, uniformly.

        The base class draws from every applicable child (``children``, in graph order). A
        subclass may narrow the draw, e.g. to children its own values do not predict to be
        harmful; it must return a non-empty sublist of ``children``.
        """
        return children

    @property
    def choice_bonus_tasks(self) -> frozenset[str]:
        """The tasks at which :meth:`choice_bonus` is added to the choice (none here; read once, when
        the agent is made)."""
        return frozenset()

    def choice_bonus(self, task: str, state: Any, child: str) -> float:
        """A term added to ``V + C~`` when ``task`` chooses among its children in ``state``.

        It steers every choice (acting, greedy paths, and the child a completion update
        bootstraps from) and nothing else: it is never stored, and values reported and learned
        (``V``, ``C``) do not include it. A subclass overrides this and
        :attr:`choice_bonus_tasks` (e.g. to add a person's own relief values at the Root).
        The base class adds nothing.

        Args:
            task: One of :attr:`choice_bonus_tasks`.
            state: The observation.
            child: A child of ``task`` applicable in ``state``.
        """
        return 0.0

    def _evaluate(self, name: str, state: Any, cache: dict[str, _Evaluation],
                  memo: dict[Any, _Evaluation] | None = None) -> _Evaluation:
        """EvaluateMaxNode: returns (value, leaf primitive, greedy child) of ``name`` in ``state``.

        ``cache`` holds this state's evaluations by node; ``memo`` (see :meth:`explain`) those of
        other states, by the items of the state the node's subtree reads.
        """
        found = cache.get(name)
        if found is not None:
            return found
        plan = self._plans.get(name)
        if plan is None:
            abstract = self._graph.primitives[name].abstract
            result = (self._tables.v.get((name, canonical_state(abstract(state))), self._hparams.initial_value),
                      name, name)
            cache[name] = result
            return result
        memo_key = None
        if memo is not None:
            items = self._memo_items.get(name)
            if items is not None:
                memo_key = (name, items(state))
                found = memo.get(memo_key)
                if found is not None:
                    cache[name] = found
                    return found
        # The same as choosing by V + C~ over _available(task, state), written out with the
        # graph's functions bound in advance: policy queries and training spend their time here.
        task, entries, allowed, plain = plan
        table, initial = self._tables.c, self._hparams.initial_value
        shared_key = canonical_state(task.abstract(state)) if plain and not task.child_abstract else None
        best_score = best_value = 0.0
        best_leaf = best_child = None
        for child, sub_terminal, abstract in entries:
            if sub_terminal is not None and sub_terminal(state):
                continue
            if allowed is not None and not allowed(state, child):
                continue
            evaluated = cache.get(child)
            child_value, leaf, _ = evaluated if evaluated is not None else self._evaluate(child, state, cache, memo)
            if plain:
                key = shared_key if shared_key is not None else canonical_state(abstract(state))
                score = child_value + table.get((name, key, child), initial)
            else:
                score = child_value + self._c_inside(task, state, child)
            if best_child is None or score > best_score:
                best_score, best_value, best_leaf, best_child = score, child_value, leaf, child
        if best_child is None:
            self._available(task, state)  # raises NoApplicableChildError, naming the task
        if plain:
            result = (best_score, best_leaf, best_child)  # C~ is C here: the choice's score is the value
        else:
            result = (best_value + self._c_outside(task, state, best_child), best_leaf, best_child)
        cache[name] = result
        if memo_key is not None:
            memo[memo_key] = result
        return result

    def _available(self, task: Task, state: Any) -> list[str]:
        children = self._graph.available_children(task.name, state)
        if not children:
            raise NoApplicableChildError(
                f"task {task.name!r} is not terminal in state {state!r} but none of its "
                f"children {list(task.children)} is applicable"
            )
        return children

    def evaluate_max_node(self, task: str, state: Any) -> tuple[float, str]:
        """Dietterich's ``EvaluateMaxNode``: the greedy value of ``task`` and its leaf primitive.

        Children are chosen by ``C~ + V`` (ties: earlier child in ``Task.children``) and the
        value reported is ``V + C`` (outside completion).

        Args:
            task: A task or primitive name.
            state: An environment observation where ``task`` is not terminal.

        Returns:
            ``(value, primitive_name)``.

        Raises:
            NoApplicableChildError: If some task on the greedy path has no applicable child.
        """
        value, leaf, _ = self._evaluate(task, state, {})
        return value, leaf

    def value(self, task: str, state: Any) -> float:
        """Returns ``V(task, s)``; 0 if ``task`` is composite and terminal in ``state``.

        Args:
            task: A task or primitive name.
            state: An environment observation.
        """
        if task in self._graph.tasks and self._graph.tasks[task].is_terminal(state):
            return 0.0
        return self.evaluate_max_node(task, state)[0]

    def q(self, task: str, state: Any, child: str, *, inside: bool = False) -> float:
        """Returns ``Q(task, s, child) = V(child, s) + C(task, s, child)``.

        Args:
            task: A composite task.
            state: An environment observation.
            child: A child of ``task``.
            inside: Use the inside completion ``C~`` (with pseudo-reward) instead of ``C``.

        Raises:
            KeyError: If ``child`` is not a child of ``task``.
        """
        node = self._graph.task(task)
        if child not in node.children:
            raise KeyError(f"{child!r} is not a child of task {task!r}; children are {list(node.children)}")
        completion = self._c_inside(node, state, child) if inside else self._c_outside(node, state, child)
        return self.value(child, state) + completion

    def greedy_child(self, task: str, state: Any) -> str:
        """Returns the child ``task`` would choose greedily in ``state`` (by ``C~ + V``).

        Args:
            task: A composite task, not terminal in ``state``.
            state: An environment observation.
        """
        return self._evaluate(task, state, {})[2]

    def decompose(self, state: Any, task: str | None = None) -> Decomposition:
        """Decomposes ``V(task, s)`` along the greedy path into ``V(leaf) + sum of C``.

        Args:
            state: An environment observation.
            task: The task to decompose; the root by default.

        Raises:
            ValueError: If ``task`` is terminal in ``state``.
        """
        return self._decompose(state, self._graph.root if task is None else task, {})

    def explain(self, state: Any, task: str | None = None,
                memo: dict[Any, Any] | None = None) -> tuple[Decomposition, dict[str, float]]:
        """:meth:`decompose` and the task's choice values, from one evaluation of the hierarchy.

        Args:
            state: The observation.
            task: The task to explain (default: the root).
            memo: A dict the caller keeps from call to call **while the tables do not change**
                (a new one after any update): sub-tasks whose graph declares what they read
                (:meth:`TaskGraph.subtree_reads`) keep their values in it by those items of the
                state, so that states which differ elsewhere do not evaluate them again.

        Returns:
            The decomposition of ``V(task, s)`` and ``{child: Q~(task, s, child)}`` (``V + C~``,
            what the choice is made by) for every child applicable in ``state``; the same as
            :meth:`decompose` and :meth:`q` with ``inside=True``, at about half their cost.

        Raises:
            ValueError: If ``task`` is terminal in ``state``.
        """
        name = self._graph.root if task is None else task
        cache: dict[str, _Evaluation] = {}
        decomposition = self._decompose(state, name, cache, memo)
        node = self._graph.tasks[name]
        values = {}
        for child in self._graph.available_children(name, state):
            sub = self._graph.tasks.get(child)
            v = 0.0 if sub is not None and sub.is_terminal(state) else self._evaluate(child, state, cache, memo)[0]
            values[child] = v + self._c_inside(node, state, child)
        return decomposition, values

    def choice(self, state: Any, memo: dict[Any, Any] | None = None) -> tuple[tuple[str, ...], dict[str, float]]:
        """The greedy path from the root and the root's choice values: :meth:`explain` without
        the decomposition's per-step completions, for answering "what would it do" quickly.

        Args:
            state: The observation (the root must not be terminal in it).
            memo: As for :meth:`explain`.

        Returns:
            ``(path, values)``: the node names from the root down to the primitive (the
            decomposition's ``path``), and ``{child: V + C~}`` of the root's applicable children.
        """
        root = self._graph.tasks[self._graph.root]
        cache: dict[str, _Evaluation] = {}
        values: dict[str, float] = {}
        best: str | None = None
        best_key: tuple | None = None
        # With one abstraction for every child and no pseudo-reward, C~ is C (plus any bonus)
        # under one key: computed once rather than per child.
        shared = root.pseudo_reward is None and not root.child_abstract and self._inside_is_outside
        if shared:
            key, table, initial = canonical_state(root.abstract(state)), self._tables.c, self._hparams.initial_value
            bonus = root.name in self._bonus_tasks
        _, entries, allowed, _ = self._plans[root.name]
        for child, sub_terminal, _ in entries:  # the root's available children, in order
            if sub_terminal is not None and sub_terminal(state):
                continue
            if allowed is not None and not allowed(state, child):
                continue
            items = self._memo_items.get(child) if memo is not None else None
            memo_key = (child, items(state)) if items is not None else None
            evaluated = memo.get(memo_key) if memo_key is not None else None
            v = (evaluated if evaluated is not None else self._evaluate(child, state, cache, memo))[0]
            if shared:
                completion = table.get((root.name, key, child), initial)
                if bonus:
                    completion += self.choice_bonus(root.name, state, child)
            else:
                completion = self._c_inside(root, state, child)
            values[child] = score = v + completion
            if best is None or score > values[best]:  # the root's choice, as _evaluate makes it
                best, best_key = child, memo_key
        if best is None:
            self._available(root, state)  # raises NoApplicableChildError, naming the task
        # The greedy path below a memoised task depends only on what its subtree reads, so it is
        # memoised with the task's value (under a key no task's value uses).
        tail = memo.get((_PATH, best_key)) if best_key is not None else None
        if tail is None:
            below = []
            name = best
            while name in self._plans:
                name = self._evaluate(name, state, cache, memo)[2]
                below.append(name)
            tail = tuple(below)
            if best_key is not None:
                memo[(_PATH, best_key)] = tail
        return (root.name, best, *tail), values

    def _decompose(self, state: Any, name: str, cache: dict[str, _Evaluation],
                   memo: dict[Any, _Evaluation] | None = None) -> Decomposition:
        if self._graph.task(name).is_terminal(state):
            raise ValueError(f"task {name!r} is terminal in state {state!r}; nothing to decompose")
        steps: list[DecompositionStep] = []
        initial = self._hparams.initial_value
        while name in self._graph.tasks:
            node = self._graph.tasks[name]
            child = self._evaluate(name, state, cache, memo)[2]
            key = node.key(child, state)
            completion = self._tables.c.get((name, key, child), initial)  # _c_outside, key computed once
            inside = completion if self._plans[name][3] else self._c_inside(node, state, child)
            steps.append(DecompositionStep(task=name, child=child, key=key, completion=completion,
                                           completion_inside=inside))
            name = child
        leaf_value = self._v_primitive(self._graph.primitives[name], state)
        total = leaf_value + sum(step.completion for step in steps)
        return Decomposition(state, tuple(steps), name, leaf_value, total)

    def greedy_action(self, state: Any) -> int:
        """Returns the hierarchical-greedy environment action in ``state``.

        Args:
            state: An environment observation where the root is not terminal.
        """
        return self._graph.primitives[self.evaluate_max_node(self._graph.root, state)[1]].action

    # -- tables ------------------------------------------------------------------------------

    def table_entries(self) -> int:
        """Returns the number of stored values (``V`` + ``C`` + ``C~`` entries)."""
        return self._tables.entries()

    def table_entries_by_node(self) -> dict[str, int]:
        """Returns the number of stored values per node name (tasks and primitives)."""
        counts: dict[str, int] = {}
        for name, *_ in self._iter_keys():
            counts[name] = counts.get(name, 0) + 1
        return counts

    def _iter_keys(self) -> Iterator[tuple[Any, ...]]:
        yield from self._tables.v
        yield from self._tables.c
        yield from self._tables.c_inside

    # -- learning ------------------------------------------------------------------------------

    def _count_visit(self, node: str) -> None:
        self._visits[node] = self._visits.get(node, 0) + 1

    def _choose(self, task: Task, state: Any, explore: bool) -> str:
        children = self._available(task, state)
        if explore:
            epsilon = self.epsilon(task.name)
            if epsilon > 0.0 and self._rng.random() < epsilon:
                pool = self.exploration_children(task.name, state, children)
                return pool[int(self._rng.integers(len(pool)))]
        return self._evaluate(task.name, state, {})[2]

    def _update_primitive(self, primitive: Primitive, state: Any, reward: float) -> None:
        key = (primitive.name, primitive.key(state))
        alpha = self.alpha(primitive.name)
        old = self._tables.v.get(key, self._hparams.initial_value)
        self._tables.v[key] = (1.0 - alpha) * old + alpha * reward

    def _update_completion(self, frame: _Frame, next_state: Any, task_done: bool) -> None:
        task = frame.task
        child = frame.child
        assert child is not None
        if task_done:
            target_outside = 0.0
            target_inside = float(task.pseudo_reward(next_state)) if task.pseudo_reward is not None else 0.0
        else:
            children = self._graph.available_children(task.name, next_state)
            if not children:
                # Only an interrupted task can get here (a running one would fail to choose):
                # with nothing to bootstrap from, the sample is dropped.
                return
            cache: dict[str, _Evaluation] = {}
            best: tuple[float, float, str] | None = None
            for option in children:
                option_value = self._evaluate(option, next_state, cache)[0]
                score = option_value + self._c_inside(task, next_state, option)
                if best is None or score > best[0]:
                    best = (score, option_value, option)
            assert best is not None
            target_inside, best_value, best_child = best
            target_outside = best_value + self._c_outside(task, next_state, best_child)
        alpha = self.alpha(task.name)
        gamma = self._hparams.gamma
        initial = self._hparams.initial_value
        separate_inside = task.pseudo_reward is not None
        elapsed = 0.0
        last = len(frame.trace) - 1
        # Walk from the most recent state back to where the child started, so that each
        # state's discount is gamma to the duration between it and s'.
        for index in range(last, -1, -1):
            state, duration = frame.trace[index]
            elapsed += duration
            if index > 0 and not self._hparams.all_states_update:
                continue
            discount = gamma**elapsed
            key = (task.name, task.key(child, state), child)
            old = self._tables.c.get(key, initial)
            self._tables.c[key] = (1.0 - alpha) * old + alpha * discount * target_outside
            if separate_inside:
                old_inside = self._tables.c_inside.get(key, initial)
                self._tables.c_inside[key] = (1.0 - alpha) * old_inside + alpha * discount * target_inside

    # -- episodes ------------------------------------------------------------------------------

    def start(
        self,
        obs: Any,
        *,
        mode: ExecutionMode | str = ExecutionMode.RECURSIVE,
        learn: bool = False,
        explore: bool | None = None,
    ) -> MaxQController:
        """Starts a step-driven episode in ``obs`` (for callers that own the loop).

        Args:
            obs: The first observation.
            mode: Recursive or hierarchical-greedy execution.
            learn: Update the tables (recursive mode only). A learning episode advances the
                episode counter when it ends.
            explore: Use epsilon-greedy choices; defaults to ``learn``.

        Raises:
            ValueError: If learning or exploring is asked for in hierarchical-greedy mode.
        """
        explore = learn if explore is None else explore
        return MaxQController(self, obs, mode=ExecutionMode(mode), learn=learn, explore=explore)

    def run_episode(
        self,
        env: gym.Env,
        *,
        mode: ExecutionMode | str = ExecutionMode.RECURSIVE,
        learn: bool = False,
        explore: bool | None = None,
        seed: int | None = None,
        options: dict[str, Any] | None = None,
    ) -> EpisodeStats:
        """Runs one episode of ``env``.

        Args:
            env: A Gymnasium env with a ``Discrete`` action space.
            mode: Recursive or hierarchical-greedy execution.
            learn: Update the tables (recursive mode only).
            explore: Use epsilon-greedy choices; defaults to ``learn``.
            seed: Passed to ``env.reset``.
            options: Passed to ``env.reset``.

        Returns:
            The episode's summary.
        """
        check_discrete_actions(env, {p.action for p in self._graph.primitives.values()})
        return run_controller(
            env,
            lambda obs: self.start(obs, mode=mode, learn=learn, explore=explore),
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
        """Runs one learning, exploring, recursive episode of ``env``.

        Args:
            env: A Gymnasium env with a ``Discrete`` action space.
            seed: Passed to ``env.reset``.
            options: Passed to ``env.reset``.
        """
        return self.run_episode(
            env, mode=ExecutionMode.RECURSIVE, learn=True, explore=True, seed=seed, options=options
        )

    def _finish_episode(self) -> None:
        self._episodes += 1


class MaxQController:
    """One episode of a :class:`MaxQAgent`, driven one primitive at a time.

    Use :meth:`MaxQAgent.start` to make one. Call :meth:`act`, execute the action, then
    :meth:`observe` its outcome, until :attr:`done`.

    Args:
        agent: The agent.
        obs: The first observation.
        mode: Execution mode.
        learn: Update the agent's tables.
        explore: Use epsilon-greedy choices.

    Raises:
        ValueError: If learning or exploring is asked for in hierarchical-greedy mode.
    """

    def __init__(
        self,
        agent: MaxQAgent,
        obs: Any,
        *,
        mode: ExecutionMode,
        learn: bool,
        explore: bool,
    ) -> None:
        if mode is ExecutionMode.HIERARCHICAL_GREEDY and (learn or explore):
            raise ValueError(
                "hierarchical-greedy execution is for evaluation only: MAXQ-Q's updates assume "
                "the recursive call stack (use mode='recursive' to learn or explore)"
            )
        self._agent = agent
        self._graph = agent.graph
        self._mode = mode
        self._learn = learn
        self._explore = explore
        self._state = obs
        self._stack: list[_Frame] = []
        self._pending: Primitive | None = None
        self._path: tuple[str, ...] = ()
        self._tracker = ReturnTracker(agent.hparams.gamma)
        root = self._graph.task(self._graph.root)
        self._done = bool(root.is_terminal(obs))
        self._tracker.terminated = self._done
        if not self._done and mode is ExecutionMode.RECURSIVE:
            self._push(root)

    def copy(self) -> MaxQController:
        """An independent copy of this episode's execution (call stack, pending action, return
        so far) over the same agent: one to go back to if a step has to be undone."""
        twin = copy.copy(self)
        twin._stack = [_Frame(f.task, f.child, list(f.trace)) for f in self._stack]
        twin._tracker = copy.copy(self._tracker)
        return twin

    @property
    def done(self) -> bool:
        """Whether the episode is over (root ended, env terminated or truncated)."""
        return self._done

    @property
    def state(self) -> Any:
        """The current observation."""
        return self._state

    @property
    def call_stack(self) -> tuple[str, ...]:
        """Names of the active tasks, root first, then the pending primitive if any."""
        if self._mode is ExecutionMode.HIERARCHICAL_GREEDY:
            return self._path
        names = tuple(frame.task.name for frame in self._stack)
        return names + ((self._pending.name,) if self._pending is not None else ())

    @property
    def explore(self) -> bool:
        """Whether choices are epsilon-greedy; may change between steps (on-line training
        explores only in some situations, e.g. when the person is stressed)."""
        return self._explore

    @explore.setter
    def explore(self, value: bool) -> None:
        if value and self._mode is ExecutionMode.HIERARCHICAL_GREEDY:
            raise ValueError("hierarchical-greedy execution does not explore")
        self._explore = bool(value)

    @property
    def awaiting_outcome(self) -> bool:
        """True between :meth:`act` and its :meth:`observe`."""
        return self._pending is not None

    @property
    def learning(self) -> bool:
        """Whether :meth:`observe` updates the agent's tables."""
        return self._learn

    def _push(self, task: Task) -> None:
        self._stack.append(_Frame(task))
        if self._learn:
            self._agent._count_visit(task.name)

    def act(self) -> int:
        """Chooses and returns the next environment action.

        Raises:
            RuntimeError: If the episode is over or the last action was not observed.
        """
        if self._done:
            raise RuntimeError("the episode is over")
        if self._pending is not None:
            raise RuntimeError("observe() the outcome of the previous action before acting again")
        if self._mode is ExecutionMode.HIERARCHICAL_GREEDY:
            decomposition = self._agent.decompose(self._state)
            self._path = decomposition.path
            self._pending = self._graph.primitives[decomposition.primitive]
            return self._pending.action
        frame = self._stack[-1]
        while True:
            child = self._agent._choose(frame.task, self._state, self._explore)
            frame.child = child
            frame.trace = []
            primitive = self._graph.primitives.get(child)
            if primitive is not None:
                self._pending = primitive
                return primitive.action
            self._push(self._graph.tasks[child])
            frame = self._stack[-1]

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
            terminated: The env's ``terminated`` flag (ends every task).
            truncated: The env's ``truncated`` flag (interrupts every task).
            duration: The primitive's SMDP duration.

        Raises:
            RuntimeError: If there is no action awaiting its outcome.
        """
        primitive = self._pending
        if primitive is None:
            raise RuntimeError("observe() called without a pending action; call act() first")
        self._pending = None
        state = self._state
        agent = self._agent
        self._tracker.add(reward, duration)
        cap = agent.hparams.max_episode_steps
        truncated = truncated or (cap is not None and self._tracker.steps >= cap)
        if self._learn:
            agent._count_visit(primitive.name)
            agent._update_primitive(primitive, state, reward)
        self._state = next_obs
        if self._mode is ExecutionMode.HIERARCHICAL_GREEDY:
            root_done = terminated or self._graph.task(self._graph.root).is_terminal(next_obs)
            self._end_if(root_done, truncated)
            return
        for frame in self._stack:
            frame.trace.append((state, duration))
        own_done = [terminated or bool(frame.task.is_terminal(next_obs)) for frame in self._stack]
        depth = len(self._stack)
        # A persisting task also ends when its child completes, unless persist(s') holds
        # (see Task.persist); computed bottom-up because a child's completion depends on it.
        for i in range(depth - 1, -1, -1):
            task = self._stack[i].task
            child_completed = i == depth - 1 or own_done[i + 1]
            if task.persist is not None and child_completed and not own_done[i] and not task.persist(next_obs):
                own_done[i] = True
        stop = next((i for i, done in enumerate(own_done) if done), 0 if truncated else depth)
        # Bottom-up, as in the recursive algorithm: a child's tables are updated before its
        # parent bootstraps from them.
        for i in range(depth - 1, -1, -1):
            frame = self._stack[i]
            child_completed = i == depth - 1 or own_done[i + 1]
            if not child_completed:
                continue
            if self._learn:
                agent._update_completion(frame, next_obs, task_done=own_done[i])
            frame.child = None
            frame.trace = []
        del self._stack[stop:]
        self._end_if(not self._stack and own_done[0], truncated or not self._stack)

    def _end_if(self, root_done: bool, stop: bool) -> None:
        if not (root_done or stop):
            return
        self._done = True
        self._tracker.terminated = root_done
        self._tracker.truncated = not root_done
        if self._learn:
            self._agent._finish_episode()

    def stats(self) -> EpisodeStats:
        """Returns the episode summary so far."""
        return self._tracker.stats()
