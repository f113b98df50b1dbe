"""V(root, s) = V(leaf, s) + the completions C along the greedy path (Dietterich eq. 10)."""

from __future__ import annotations

import numpy as np
import pytest

from services.deliberation.maxq import MaxQAgent, Primitive, Task, TaskGraph
from services.deliberation.maxq.taxi import IN_TAXI, decode_taxi, taxi_task_graph


def never(state: object) -> bool:
    return False


def pseudo_graph() -> TaskGraph:
    return TaskGraph(
        "Root",
        [
            Task("Root", ("A", "p3"), never),
            Task("A", ("p1", "p2"), never, pseudo_reward=lambda s: -100.0),
        ],
        [Primitive("p1", 0), Primitive("p2", 1), Primitive("p3", 2)],
    )


def test_hand_built_tables_decompose_with_inside_choice_and_outside_report() -> None:
    agent = MaxQAgent(pseudo_graph())
    t = agent.tables
    s = 0
    t.v.update({("p1", s): -1.0, ("p2", s): -2.0, ("p3", s): -5.0})
    # Inside A the pseudo-reward makes p1 look bad (-11 vs -5), though outside it is better.
    t.c_inside.update({("A", s, "p1"): -10.0, ("A", s, "p2"): -3.0})
    t.c.update({("A", s, "p1"): -1.0, ("A", s, "p2"): -4.0, ("Root", s, "A"): 2.0, ("Root", s, "p3"): 0.0})

    d = agent.decompose(s)

    assert d.path == ("Root", "A", "p2")
    terms = [(step.task, step.child, step.completion) for step in d.steps]
    assert terms == [("Root", "A", 2.0), ("A", "p2", -4.0)]
    assert d.steps[1].completion_inside == -3.0
    assert d.primitive_value == -2.0
    assert d.total == -4.0 == agent.value("Root", s)
    assert agent.value("A", s) == -6.0
    assert agent.q("A", s, "p1") == -2.0 and agent.q("A", s, "p1", inside=True) == -11.0
    assert agent.evaluate_max_node("Root", s) == (-4.0, "p2")


def test_ties_are_broken_by_children_order() -> None:
    agent = MaxQAgent(pseudo_graph())
    assert agent.greedy_child("A", 0) == "p1"
    assert agent.decompose(0).path == ("Root", "A", "p1")


def reference_value(agent: MaxQAgent, name: str, s: int) -> tuple[float, list[float], str]:
    """Independent EvaluateMaxNode: returns (value, completions on the path, leaf)."""
    graph = agent.graph
    if name in graph.primitives:
        return agent.tables.v.get((name, graph.primitives[name].key(s)), 0.0), [], name
    task = graph.tasks[name]
    best = None
    for child in graph.available_children(name, s):
        value, terms, leaf = reference_value(agent, child, s)
        completion = agent.tables.c.get((name, task.key(child, s), child), 0.0)
        if best is None or value + completion > best[0]:
            best = (value + completion, terms + [completion], leaf)
    assert best is not None
    return best


def test_identity_holds_on_random_tables_over_every_taxi_state() -> None:
    graph = taxi_task_graph()
    agent = MaxQAgent(graph)
    rng = np.random.default_rng(7)
    states = range(500)
    for s in states:
        for name, primitive in graph.primitives.items():
            agent.tables.v.setdefault((name, primitive.key(s)), float(rng.normal()))
        for name, task in graph.tasks.items():
            for child in task.children:
                agent.tables.c.setdefault((name, task.key(child, s), child), float(rng.normal()))
    checked = 0
    for s in states:
        taxi = decode_taxi(s)
        if taxi.passenger == taxi.destination:
            continue
        d = agent.decompose(s)
        value, terms, leaf = reference_value(agent, "Root", s)
        assert d.primitive == leaf
        assert d.total == pytest.approx(value)
        assert d.total == pytest.approx(d.primitive_value + sum(step.completion for step in d.steps))
        assert d.total == pytest.approx(agent.value("Root", s))
        assert sorted(step.completion for step in d.steps) == pytest.approx(sorted(terms))
        assert d.path[1] == ("Put" if taxi.passenger == IN_TAXI else "Get")
        checked += 1
    assert checked == 400


def test_explain_is_decompose_and_the_inside_choice_values_in_one_evaluation() -> None:
    agent = MaxQAgent(pseudo_graph())
    t = agent.tables
    t.v.update({("p1", 0): -1.0, ("p2", 0): -2.0, ("p3", 0): -5.0})
    t.c_inside.update({("A", 0, "p1"): -10.0, ("A", 0, "p2"): -3.0})
    t.c.update({("A", 0, "p1"): -1.0, ("A", 0, "p2"): -4.0, ("Root", 0, "A"): 2.0, ("Root", 0, "p3"): 0.0})
    d, values = agent.explain(0)
    assert d == agent.decompose(0)
    assert values == {"A": agent.q("Root", 0, "A", inside=True), "p3": agent.q("Root", 0, "p3", inside=True)}
    d_a, values_a = agent.explain(0, task="A")
    assert d_a == agent.decompose(0, task="A") and values_a == {"p1": -11.0, "p2": -5.0}


def test_explain_agrees_with_decompose_and_q_on_random_taxi_tables() -> None:
    graph = taxi_task_graph()
    agent = MaxQAgent(graph)
    rng = np.random.default_rng(11)
    for s in range(500):
        for name, primitive in graph.primitives.items():
            agent.tables.v.setdefault((name, primitive.key(s)), float(rng.normal()))
        for name, task in graph.tasks.items():
            for child in task.children:
                agent.tables.c.setdefault((name, task.key(child, s), child), float(rng.normal()))
    for s in range(500):
        if decode_taxi(s).passenger == decode_taxi(s).destination:
            continue
        d, values = agent.explain(s)
        assert d == agent.decompose(s)
        assert values == {c: agent.q("Root", s, c, inside=True) for c in graph.available_children("Root", s)}
