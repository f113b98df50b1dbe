"""MAXQ task graphs declared as data.

A task graph is a directed acyclic graph whose leaves are :class:`Primitive` actions (one
environment action each) and whose inner nodes are composite :class:`Task` s (Dietterich's
sub-tasks ``M_i = (T_i, A_i, R~_i)``). Each task carries its termination predicate, its
state abstraction and an optional pseudo-reward as plain callables over the environment's
observation; the learner stores its tables by task *name*, never by position.

Functions cannot be hashed reliably, so every node declares an ``abstraction_id`` string:
a version label for its functions (abstraction, and by convention also termination,
availability and pseudo-reward). :meth:`TaskGraph.graph_hash` covers names, children order,
levels, actions and these labels. Change a label whenever a function's meaning changes, and
saved tables learned under the old meaning will refuse to load.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable, Hashable, Iterable, Mapping
from dataclasses import dataclass, field
from types import MappingProxyType
from typing import Any

from services.deliberation.maxq.states import StateKey, canonical_state

__all__ = [
    "GRAPH_HASH_SCHEMA",
    "IDENTITY_ABSTRACTION_ID",
    "GraphError",
    "Primitive",
    "Task",
    "TaskGraph",
]

IDENTITY_ABSTRACTION_ID = "identity"
"""The ``abstraction_id`` of a node that uses the default (identity) abstraction."""

GRAPH_HASH_SCHEMA = "brian.maxq.task-graph/1"
"""Label of the structure hashed by :meth:`TaskGraph.graph_hash`; bumped if it changes."""

Abstraction = Callable[[Any], Hashable]
"""Maps an environment observation to the (hashable) state a table is keyed by."""


class GraphError(ValueError):
    """Raised when a task graph is malformed (unknown children, cycles, unreachable nodes)."""


def _check_name(name: object, what: str) -> None:
    if not isinstance(name, str) or not name:
        raise GraphError(f"{what} name must be a non-empty str, got {name!r}")


@dataclass(frozen=True, eq=False)
class Primitive:
    """A primitive action: a leaf of the task graph that executes one environment action.

    Primitives always terminate after one environment step and have no pseudo-reward. The
    learner stores ``V(primitive, abstract(s))``, the expected immediate reward.

    Parameters:
        name: Unique node name (shared namespace with tasks).
        action: The environment action (an element of a ``Discrete`` action space).
        abstract: State abstraction for ``V``; a primitive whose reward never depends on
            the state can map every state to ``()`` and needs a single table entry.
        abstraction_id: Version label of ``abstract`` (see the module docstring).
        description: Free text for documentation and logs.
        reads: What ``abstract`` reads of the observation, or None if unknown: items
            (``state[i]`` for an ``i``) or features (a function of the state, when the
            abstraction uses only, say, whether an item has one value). Declaring them lets an
            agent memoise the values of sub-tasks across states that agree on them
            (:meth:`~.maxq.MaxQAgent.explain`); a wrong declaration gives wrong values there,
            so test it (``tests/unit/task/test_task_graph_reads.py``).
    """

    name: str
    action: int
    abstract: Abstraction = canonical_state
    abstraction_id: str = IDENTITY_ABSTRACTION_ID
    description: str = ""
    reads: tuple[Any, ...] | None = None

    def __post_init__(self) -> None:
        _check_name(self.name, "primitive")
        if isinstance(self.action, bool) or not isinstance(self.action, int):
            try:
                object.__setattr__(self, "action", int(self.action))
            except (TypeError, ValueError) as exc:
                raise GraphError(
                    f"primitive {self.name!r}: action must be an int, got {self.action!r}"
                ) from exc
        if self.abstract is not canonical_state and self.abstraction_id == IDENTITY_ABSTRACTION_ID:
            raise GraphError(
                f"primitive {self.name!r} has a custom abstraction: declare an abstraction_id"
            )

    def key(self, state: Any) -> StateKey:
        """Returns the canonical abstracted key of ``state`` for this primitive's ``V``.

        Args:
            state: An environment observation.
        """
        return canonical_state(self.abstract(state))


@dataclass(frozen=True, eq=False)
class Task:
    """A composite sub-task ``M_i = (T_i, A_i, R~_i)`` of a MAXQ task graph.

    Parameters:
        name: Unique node name (shared namespace with primitives).
        children: Names of child tasks or primitives, in tie-breaking order: when two
            children have equal value the earlier one wins (the "ordered" in ordered-GLIE).
        is_terminal: ``T_i``: true in the states where this task has ended. A composite
            child is only applicable in states where its own predicate is false.
        abstract: Default abstraction for the completion values ``C(i, s, child)``.
        child_abstract: Per-child abstractions overriding ``abstract``. Dietterich's safe
            abstractions are per Q-node (per task/child edge), e.g. in Taxi ``C(Get, s,
            Navigate)`` needs only the passenger's source while ``C(Get, s, Pickup)`` also
            needs the taxi position.
        pseudo_reward: ``R~_i(s')``, evaluated only when the task terminates in ``s'``; used
            only to choose actions inside the task (the ``C~`` table), never reported to
            parents. ``None`` means zero, and then ``C~`` and ``C`` coincide and are stored once.
        child_available: Optional ``(state, child_name) -> bool`` restricting which children
            may be chosen in a state (e.g. Taxi's ``Get`` may only navigate to the source).
        persist: Optional ``state -> bool``. When set, the task also ends each time one of its
            children completes, unless ``persist(s')`` holds in the state reached. This gives
            sub-tasks that act once per invocation (``persist=lambda s: False``), or that go on
            only while a condition holds (an instruction repeated while the person does not
            respond), in domains where every decision state looks alike on entry and exit, so
            that no termination predicate of the state alone can say "done". ``None`` keeps
            plain MAXQ termination by ``is_terminal`` only.
        level: Level in the hierarchy (root 0). ``None`` means the longest path from the
            root. Exploration schedules are assigned per level.
        abstraction_id: Version label of this task's functions (see the module docstring).
            Required whenever ``abstract`` or ``child_abstract`` is not the default.
        description: Free text for documentation and logs.
        reads: What this task's functions (its abstractions, termination, availability and
            pseudo-reward) read of the observation: items or features, or None if unknown;
            see :attr:`Primitive.reads` and :meth:`TaskGraph.subtree_reads`.
    """

    name: str
    children: tuple[str, ...]
    is_terminal: Callable[[Any], bool]
    abstract: Abstraction = canonical_state
    child_abstract: Mapping[str, Abstraction] = field(default_factory=dict)
    pseudo_reward: Callable[[Any], float] | None = None
    child_available: Callable[[Any, str], bool] | None = None
    level: int | None = None
    abstraction_id: str = IDENTITY_ABSTRACTION_ID
    description: str = ""
    persist: Callable[[Any], bool] | None = None
    reads: tuple[Any, ...] | None = None

    def __post_init__(self) -> None:
        _check_name(self.name, "task")
        if isinstance(self.children, str):
            raise GraphError(f"task {self.name!r}: children must be a sequence of names, not a str")
        object.__setattr__(self, "children", tuple(self.children))
        object.__setattr__(self, "child_abstract", MappingProxyType(dict(self.child_abstract)))
        if not self.children:
            raise GraphError(f"task {self.name!r} has no children")
        for child in self.children:
            _check_name(child, f"child of task {self.name!r}")
        duplicates = sorted({c for c in self.children if self.children.count(c) > 1})
        if duplicates:
            raise GraphError(f"task {self.name!r} lists children more than once: {duplicates}")
        strays = sorted(set(self.child_abstract) - set(self.children))
        if strays:
            raise GraphError(
                f"task {self.name!r}: child_abstract names non-children {strays}; "
                f"children are {list(self.children)}"
            )
        if self.level is not None and (isinstance(self.level, bool) or self.level < 0):
            raise GraphError(f"task {self.name!r}: level must be a non-negative int")
        custom = self.abstract is not canonical_state or bool(self.child_abstract)
        if custom and self.abstraction_id == IDENTITY_ABSTRACTION_ID:
            raise GraphError(f"task {self.name!r} has a custom abstraction: declare an abstraction_id")

    def key(self, child: str, state: Any) -> StateKey:
        """Returns the canonical abstracted key of ``state`` for ``C(self, ·, child)``.

        Args:
            child: One of this task's children.
            state: An environment observation.
        """
        abstraction = self.child_abstract.get(child, self.abstract)
        return canonical_state(abstraction(state))


class TaskGraph:
    """A validated MAXQ task graph.

    Args:
        root: Name of the root task.
        tasks: The composite tasks.
        primitives: The primitive actions.
        name: Optional label of the graph (e.g. ``"taxi"``); part of the hash.

    Raises:
        GraphError: If names clash, the root is missing or primitive, a child is unknown,
            the graph has a cycle, some node is unreachable from the root, or explicit levels
            do not increase from parent to composite child. The message lists every problem
            found.
    """

    def __init__(
        self,
        root: str,
        tasks: Iterable[Task],
        primitives: Iterable[Primitive],
        *,
        name: str = "",
    ) -> None:
        self._name = name
        tasks = tuple(tasks)
        primitives = tuple(primitives)
        problems: list[str] = []
        by_name: dict[str, Task | Primitive] = {}
        for node in (*tasks, *primitives):
            if node.name in by_name:
                problems.append(f"node name {node.name!r} is declared more than once")
            by_name[node.name] = node
        self._tasks: Mapping[str, Task] = MappingProxyType({t.name: t for t in tasks})
        self._primitives: Mapping[str, Primitive] = MappingProxyType({p.name: p for p in primitives})
        if root not in self._tasks:
            kind = "a primitive" if root in self._primitives else "not declared"
            problems.append(f"root {root!r} must be a declared task (it is {kind})")
        for task in tasks:
            unknown = [c for c in task.children if c not in by_name]
            if unknown:
                problems.append(f"task {task.name!r} has unknown children {unknown}")
        if problems:
            raise GraphError("invalid task graph:\n  - " + "\n  - ".join(problems))
        self._root = root
        cycle = self._find_cycle()
        if cycle:
            raise GraphError("invalid task graph:\n  - cycle " + " -> ".join(cycle))
        reachable = self._reachable()
        unreachable = sorted(set(by_name) - reachable)
        if unreachable:
            problems.append(f"nodes unreachable from root {root!r}: {unreachable}")
        self._order = self._topological_order()
        self._levels, level_problems = self._resolve_levels()
        problems.extend(level_problems)
        if problems:
            raise GraphError("invalid task graph:\n  - " + "\n  - ".join(problems))
        self._hash = hashlib.sha256(
            json.dumps(self.describe(), sort_keys=True, separators=(",", ":")).encode()
        ).hexdigest()
        self._subtree_reads: dict[str, tuple[Any, ...] | None] = {}
        for node in (*self._primitives, *reversed(self._order)):  # children before parents
            self._subtree_reads[node] = self._reads_below(node)

    # -- structure -------------------------------------------------------------------------

    @property
    def name(self) -> str:
        """The graph's label."""
        return self._name

    @property
    def root(self) -> str:
        """Name of the root task."""
        return self._root

    @property
    def tasks(self) -> Mapping[str, Task]:
        """Composite tasks by name (read-only)."""
        return self._tasks

    @property
    def primitives(self) -> Mapping[str, Primitive]:
        """Primitive actions by name (read-only)."""
        return self._primitives

    @property
    def task_order(self) -> tuple[str, ...]:
        """Task names in a topological order, root first."""
        return self._order

    def is_primitive(self, name: str) -> bool:
        """Returns whether ``name`` is a primitive action.

        Args:
            name: A node name.

        Raises:
            KeyError: If ``name`` is not a node of the graph.
        """
        if name in self._primitives:
            return True
        if name in self._tasks:
            return False
        raise KeyError(f"{name!r} is not a node of task graph {self._name or self._root!r}")

    def task(self, name: str) -> Task:
        """Returns the composite task ``name``.

        Args:
            name: A task name.

        Raises:
            KeyError: If ``name`` is not a composite task.
        """
        try:
            return self._tasks[name]
        except KeyError:
            raise KeyError(f"{name!r} is not a composite task of this graph") from None

    def level(self, name: str) -> int:
        """Returns the resolved level of composite task ``name`` (root is 0).

        Args:
            name: A task name.
        """
        return self._levels[self.task(name).name]

    def available_children(self, name: str, state: Any) -> list[str]:
        """Returns the children of ``name`` that may be invoked in ``state``, in order.

        A composite child is applicable only where its termination predicate is false;
        ``child_available`` can restrict further.

        Args:
            name: A task name.
            state: An environment observation.
        """
        task = self._tasks[name]
        allowed = task.child_available
        out: list[str] = []
        for child in task.children:
            sub = self._tasks.get(child)
            if sub is not None and sub.is_terminal(state):
                continue
            if allowed is not None and not allowed(state, child):
                continue
            out.append(child)
        return out

    # -- identity --------------------------------------------------------------------------

    def describe(self) -> dict[str, Any]:
        """Returns the JSON-ready structure that :meth:`graph_hash` hashes."""
        return {
            "schema": GRAPH_HASH_SCHEMA,
            "name": self._name,
            "root": self._root,
            "tasks": [
                {
                    "name": t.name,
                    "children": list(t.children),
                    "level": self._levels[t.name],
                    "abstraction_id": t.abstraction_id,
                    "child_abstract": sorted(t.child_abstract),
                    "pseudo_reward": t.pseudo_reward is not None,
                    "child_available": t.child_available is not None,
                    # Only present when used, so graphs without it keep their hashes.
                    **({"persist": True} if t.persist is not None else {}),
                }
                for t in sorted(self._tasks.values(), key=lambda t: t.name)
            ],
            "primitives": [
                {"name": p.name, "action": p.action, "abstraction_id": p.abstraction_id}
                for p in sorted(self._primitives.values(), key=lambda p: p.name)
            ],
        }

    def subtree_reads(self, name: str) -> tuple[Any, ...] | None:
        """What the value of node ``name`` depends on in the observation, or None if unknown.

        The union of the declared ``reads`` (items and features) of the node and of every node
        below it (None if any of them is undeclared), items first. ``V(name, s)`` under any
        tables is then a function of these alone, so it may be memoised by them.
        """
        return self._subtree_reads[name]

    def _reads_below(self, name: str) -> tuple[Any, ...] | None:
        node = self._tasks.get(name) or self._primitives[name]
        if node.reads is None:
            return None
        items = set(node.reads)
        for child in getattr(node, "children", ()):
            below = self._subtree_reads[child]
            if below is None:
                return None
            items.update(below)
        return (*sorted((i for i in items if not callable(i)), key=repr),
                *sorted((f for f in items if callable(f)), key=lambda f: f.__qualname__))

    def graph_hash(self) -> str:
        """Returns the stable sha256 (hex) of the graph's declared structure.

        The hash covers the graph label, root, every node's name, children (in order),
        resolved level, primitive actions and ``abstraction_id`` labels, and whether each task
        has a pseudo-reward or availability predicate. It cannot see inside functions.
        """
        return self._hash

    # -- validation helpers ------------------------------------------------------------------

    def _find_cycle(self) -> list[str] | None:
        visiting, done = 1, 2
        colour: dict[str, int] = {}
        path: list[str] = []

        def visit(name: str) -> list[str] | None:
            colour[name] = visiting
            path.append(name)
            for child in self._tasks[name].children:
                if child not in self._tasks:
                    continue
                if colour.get(child) == visiting:
                    return path[path.index(child):] + [child]
                if child not in colour:
                    found = visit(child)
                    if found:
                        return found
            path.pop()
            colour[name] = done
            return None

        for name in self._tasks:
            if name not in colour:
                found = visit(name)
                if found:
                    return found
        return None

    def _reachable(self) -> set[str]:
        seen = {self._root}
        frontier = [self._root]
        while frontier:
            name = frontier.pop()
            task = self._tasks.get(name)
            if task is None:
                continue
            for child in task.children:
                if child not in seen:
                    seen.add(child)
                    frontier.append(child)
        return seen

    def _topological_order(self) -> tuple[str, ...]:
        order: list[str] = []
        seen: set[str] = set()

        def visit(name: str) -> None:
            seen.add(name)
            for child in self._tasks[name].children:
                if child in self._tasks and child not in seen:
                    visit(child)
            order.append(name)

        visit(self._root)
        return tuple(reversed(order))

    def _resolve_levels(self) -> tuple[dict[str, int], list[str]]:
        problems: list[str] = []
        parents: dict[str, list[str]] = {name: [] for name in self._tasks}
        for task in self._tasks.values():
            for child in task.children:
                if child in self._tasks:
                    parents[child].append(task.name)
        levels: dict[str, int] = {}
        root_task = self._tasks[self._root]
        if root_task.level not in (None, 0):
            problems.append(f"root {self._root!r} must have level 0, not {root_task.level}")
        for name in self._order:
            task = self._tasks[name]
            floor = max((levels[p] + 1 for p in parents[name]), default=0)
            if task.level is None:
                levels[name] = floor
                continue
            levels[name] = task.level
            if task.level < floor:
                low = [p for p in parents[name] if levels[p] >= task.level]
                problems.append(
                    f"task {name!r} has level {task.level} but parents {low} are at the same "
                    "level or deeper"
                )
        return levels, problems
