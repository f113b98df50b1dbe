"""What the memory-game graph declares its functions read, and the memo that relies on it.

A MAXQ agent memoises a sub-task's value by the observation items its subtree reads
(``Task.reads``, ``TaskGraph.subtree_reads``), so a declaration that misses an item would
give wrong answers to policy queries. These tests check every declaration against the
function itself on a seeded sample of observations, and that explanations with a memo are
those without, on random tables, for the plain agent and for a person's (whose relief values
steer the Root's choice and so must never be memoised).
"""

from __future__ import annotations

import itertools
import random

import pytest

from services.deliberation.learned import LearnedPolicySettings, PersonAgent, stage2_hparams
from services.deliberation.maxq import MaxQAgent
from services.deliberation.task.graph import READS, memory_game_graph
from services.deliberation.task.spaces import FAMILIES, LAST_ROBOT, OBS_NVEC, USER_STATE, U

ALL_OBS = list(itertools.product(*(range(n) for n in OBS_NVEC)))


def sample(k: int, seed: int) -> list[tuple[int, ...]]:
    return random.Random(seed).sample(ALL_OBS, k)


def declared(reads, s) -> tuple:
    return tuple(r(s) if callable(r) else s[r] for r in reads)


@pytest.mark.parametrize("fn", list(READS), ids=lambda f: f.__name__)
def test_each_function_reads_only_what_it_declares(fn) -> None:
    """Every observation (all of them): two that agree on what ``fn`` declares get one answer."""
    answers: dict[tuple, object] = {}
    for s in ALL_OBS:
        out = answers.setdefault(declared(READS[fn], s), fn(s))
        assert fn(s) == out, f"{fn.__name__} reads more than {READS[fn]} (at {s})"


def test_every_node_declares_what_its_functions_read() -> None:
    g = memory_game_graph()
    for node in (*g.tasks.values(), *g.primitives.values()):
        assert node.reads is not None, node.name
        assert node.reads == READS[node.abstract], node.name
        for f in (getattr(node, "is_terminal", None), *getattr(node, "child_abstract", {}).values()):
            if f is not None:
                assert set(READS[f]) <= set(node.reads), node.name
    assert g.subtree_reads("Encourage") == g.subtree_reads("Instruct")  # no user state, no last line
    assert USER_STATE not in g.subtree_reads("Help") and LAST_ROBOT not in g.subtree_reads("Help")


def random_tables(agent: MaxQAgent, seed: int) -> None:
    """Fill every table entry the states can reach with a random value (ties are rare)."""
    rng = random.Random(seed)
    g, t = agent.graph, agent.tables
    for s in ALL_OBS:
        for p in g.primitives.values():
            t.v.setdefault((p.name, p.key(s)), rng.uniform(-25, 5))
        for task in g.tasks.values():
            for child in task.children:
                t.c.setdefault((task.name, task.key(child, s), child), rng.uniform(-30, 60))


def explanation(agent: MaxQAgent, s, memo=None):
    d, values = agent.explain(s, memo=memo)
    path, choice_values = agent.choice(s, memo=memo)
    assert path == d.path and choice_values == values  # the quick form agrees with the full one
    return d.path, round(d.total, 9), {k: round(v, 9) for k, v in values.items()}


def test_explanations_with_a_memo_equal_those_without() -> None:
    agent = MaxQAgent(memory_game_graph(), seed=0)
    random_tables(agent, seed=2)
    memo: dict = {}
    states = sample(1500, seed=3)
    for s in states:
        assert explanation(agent, s, memo) == explanation(agent, s)
    tasks_below_root = len(agent.graph.tasks) - 1
    assert len(memo) < len(states) * tasks_below_root / 2  # states shared their sub-tasks' values


def test_a_persons_relief_values_are_never_memoised() -> None:
    settings = LearnedPolicySettings()
    agent = PersonAgent(memory_game_graph(), stage2_hparams(settings), seed=0, relief_prior=10.0)
    random_tables(agent, seed=4)
    memo: dict = {}
    stressed = [s for s in sample(3000, seed=5) if s[USER_STATE] == U["stressed"]][:300]
    for round_ in range(3):  # the relief values change between rounds, the memo stays
        for s in stressed:
            assert explanation(agent, s, memo) == explanation(agent, s)
        for i, family in enumerate(FAMILIES):
            agent.relief[family] = 5.0 + 15.0 * ((i + round_) % len(FAMILIES))
    assert "Root" not in {key[0] for key in memo}
