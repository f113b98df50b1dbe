"""The memory game's task graph: structure, hash, terminations, abstractions, the value
decomposition on visited states, and persistence of a trained agent."""

from __future__ import annotations

import dataclasses
import random
from pathlib import Path

import numpy as np
import pytest

from services.deliberation.maxq import (
    FlatQAgent,
    GraphMismatchError,
    MaxQAgent,
    TaskGraph,
    load_maxq,
    read_metadata,
    save_agent,
)
from services.deliberation.maxq.persistence import AlgorithmMismatchError
from services.deliberation.task.env import MemoryGameAssistEnv
from services.deliberation.task.graph import SECOND_LEVEL, memory_game_graph
from services.deliberation.task.spaces import FAMILIES, PRIMITIVES, A
from tests.unit.task.support import PERFECT_SENSES, SETTINGS, TRAIN_EPISODES, error_models, obs


def test_the_graph_validates_with_four_levels_under_the_root() -> None:
    g = memory_game_graph()
    assert g.root == "Root" and g.task("Root").children == ("Celebrate", "Encourage", "Instruct", "Help")
    assert {f.lower() for f in g.task("Root").children} == set(FAMILIES)
    for family, subs in SECOND_LEVEL.items():
        assert g.level(family) == 1 and g.task(family).children == tuple(subs)
        for sub, prims in subs.items():
            assert g.level(sub) == 2 and g.task(sub).children == (f"Say{sub}",)
            assert g.level(f"Say{sub}") == 3 and g.task(f"Say{sub}").children == prims
            assert all(g.is_primitive(p) for p in prims)  # the 3rd level only evokes primitives
    assert sorted((p.action, p.name) for p in g.primitives.values()) == [(i, p.name) for i, p in enumerate(PRIMITIVES)]


def test_the_third_level_is_greedy_and_the_others_start_exploring() -> None:
    agent = MaxQAgent(memory_game_graph(), SETTINGS.maxq_hparams(), seed=0)
    assert agent.epsilon("Root") == agent.epsilon("Help") == agent.epsilon("Recall") == 1.0
    assert agent.epsilon("SayRecall") == 0.0


def test_the_hash_is_stable_and_changes_with_the_graph() -> None:
    assert memory_game_graph().graph_hash() == memory_game_graph().graph_hash()
    assert other_graph().graph_hash() != memory_game_graph().graph_hash()


def other_graph() -> TaskGraph:
    """The memory graph with one abstraction relabelled (as if its meaning had changed)."""
    g = memory_game_graph()
    tasks = [dataclasses.replace(t, abstraction_id="changed") if t.name == "Instruct" else t for t in g.tasks.values()]
    return TaskGraph(g.root, tasks, list(g.primitives.values()), name=g.name)


# -- terminations, as the call stack shows them ------------------------------------------------


class Script:
    """Steers a greedy MAXQ controller through hand-made observations by setting completions."""

    def __init__(self) -> None:
        self.agent = MaxQAgent(memory_game_graph(), SETTINGS.maxq_hparams(), seed=0)
        self.graph = self.agent.graph

    def prefer(self, state: np.ndarray, task: str, child: str, value: float = 50.0) -> None:
        self.agent.tables.c[(task, self.graph.task(task).key(child, state), child)] = value

    def first(self, state: np.ndarray, path: tuple[str, ...]) -> tuple[str, ...]:
        for parent, child in zip(path, path[1:]):
            self.prefer(state, parent, child)
        self.controller = self.agent.start(state)
        self.controller.act()
        return self.controller.call_stack

    def then(self, state: np.ndarray) -> tuple[str, ...]:
        self.controller.observe(-1.0, state, False, False, 5.0)
        self.controller.act()
        return self.controller.call_stack


def test_a_one_shot_task_ends_after_its_own_primitive() -> None:
    s = Script()
    s0 = obs(human_act="flip", face_up=2, match=1, user_state="pleased")
    assert s.first(s0, ("Root", "Celebrate")) == ("Root", "Celebrate", "CelebrateMatch", "SayCelebrateMatch",
                                                 "celebrate_match")
    s1 = obs(last_robot=A["celebrate_match"], human_act="idle", face_up=2, match=1, user_state="pleased")
    s.prefer(s1, "Root", "Instruct")
    s.prefer(s1, "Instruct", "RemovePair")
    assert s.then(s1)[:3] == ("Root", "Instruct", "RemovePair")  # Celebrate is over: the Root chose again


def test_instruct_persists_while_the_person_is_idle_with_a_new_line() -> None:
    s = Script()
    s0 = obs()
    assert s.first(s0, ("Root", "Instruct", "FlipCards"))[:3] == ("Root", "Instruct", "FlipCards")
    s1 = obs(last_robot=A["instruct_flip_cards"], human_act="idle")
    s.prefer(s1, "Root", "Help", 500.0)  # the Root would leave Instruct if it were asked
    s.prefer(s1, "Instruct", "Reengage")
    assert s.then(s1)[:3] == ("Root", "Instruct", "Reengage")  # still instructing; FlipCards itself ended


def test_instruct_ends_when_the_person_responds() -> None:
    s = Script()
    s.first(obs(), ("Root", "Instruct", "FlipCards"))
    s1 = obs(last_robot=A["instruct_flip_cards"], human_act="flip", face_up=2)
    s.prefer(s1, "Root", "Encourage")
    assert s.then(s1)[:2] == ("Root", "Encourage")


def test_help_persists_while_a_question_is_heard_and_ends_after() -> None:
    s = Script()
    s0 = obs(human_act="ask_help", known=1)
    assert s.first(s0, ("Root", "Help", "Hint"))[:3] == ("Root", "Help", "Hint")
    s1 = obs(last_robot=A["help_hint"], human_act="ask_help", known=1)  # asked again
    s.prefer(s1, "Root", "Instruct", 500.0)
    s.prefer(s1, "Help", "Hint")
    assert s.then(s1)[:3] == ("Root", "Help", "Hint")  # the question is answered again
    s2 = obs(last_robot=A["help_hint"], human_act="flip", face_up=1)
    s.prefer(s2, "Root", "Encourage")
    assert s.then(s2)[:2] == ("Root", "Encourage")


# -- abstractions ------------------------------------------------------------------------------


def test_abstractions_ignore_what_their_task_does_not_need() -> None:
    g = memory_game_graph()
    a = obs(last_robot=A["help_hint"], human_act="flip", face_up=2, known=0, user_state="neutral")
    b = obs(last_robot=A["celebrate_match"], human_act="flip", face_up=2, known=1, user_state="excited")
    for child in g.task("Instruct").children:  # flipping back ignores the answer, the mood, the last line
        assert g.task("Instruct").key(child, a) == g.task("Instruct").key(child, b)
    assert g.task("Root").key("Help", a) == g.task("Root").key("Help", b)  # neither stressed
    assert g.task("Root").key("Help", a) != g.task("Root").key("Help", obs(human_act="flip", face_up=2,
                                                                            user_state="stressed"))
    for name in ("Celebrate", "Encourage", "FlipBack", "SayFlipBack", "Recall", "SayRecall"):
        task = g.task(name)
        assert all(task.key(child, a) == () for child in task.children)


def test_each_lines_value_key_determines_whether_the_line_is_desired() -> None:
    """Dietterich's safety condition for V: the reward of a primitive must depend only on its
    abstracted state. With perfect senses, every situation a random robot meets that shares a
    line's key (and where the robot heard the person right) must agree on whether the line is
    desired (the -20 of an undesired one)."""
    env = MemoryGameAssistEnv(error_models=error_models(**PERFECT_SENSES))
    g = memory_game_graph()
    rng = random.Random(5)
    seen: dict[tuple[str, object], set[bool]] = {}
    for game in range(40):
        o, _ = env.reset(seed=500 + game)
        done = False
        while not done:
            desired = env.desired()
            if env._obs_act == env._p.last_act:  # speech stays 99 % right at best: skip a misheard question
                for p in g.primitives.values():
                    seen.setdefault((p.name, p.key(o)), set()).add(p.name in desired)
            o, _, terminated, truncated, _ = env.step(rng.randrange(len(PRIMITIVES)))
            done = terminated or truncated
    pooled = sorted(key for key, values in seen.items() if len(values) > 1)
    assert not pooled
    again = g.primitives["celebrate_match"].key(obs(A["celebrate_match"], "idle", 2, 1))
    assert ("celebrate_match", again) in seen  # the games did meet the case a second celebration is in


def test_the_abstractions_store_fewer_entries_than_flat_q_on_the_same_games() -> None:
    env = MemoryGameAssistEnv()
    maxq = MaxQAgent(memory_game_graph(), SETTINGS.maxq_hparams(), seed=1)
    flat = FlatQAgent.for_env(env, SETTINGS.flat_hparams(), seed=1)
    for agent in (maxq, flat):
        for episode in range(15):
            agent.train_episode(env, seed=1 if episode == 0 else None)
    assert maxq.table_entries() < flat.table_entries() / 2


# -- the value decomposition -------------------------------------------------------------------


def reference(agent: MaxQAgent, name: str, s: np.ndarray) -> tuple[float, list[str]]:
    """An independent EvaluateMaxNode: (value, path) with ordered ties, no pseudo-rewards here."""
    g, t = agent.graph, agent.tables
    if g.is_primitive(name):
        return t.v.get((name, g.primitives[name].key(s)), agent.hparams.initial_value), [name]
    best = None
    for child in g.available_children(name, s):
        value, path = reference(agent, child, s)
        c = t.c.get((name, g.task(name).key(child, s), child), agent.hparams.initial_value)
        if best is None or value + c > best[0]:
            best = (value + c, [name] + path)
    assert best is not None
    return best


def test_decomposition_identity_holds_on_visited_states(trained_maxq) -> None:
    agent, states = trained_maxq
    assert agent.episodes_trained == TRAIN_EPISODES and len(states) > 50
    for s in states:
        d = agent.decompose(s)
        value, path = reference(agent, "Root", s)
        assert d.path == tuple(path)
        assert d.total == pytest.approx(d.primitive_value + sum(step.completion for step in d.steps))
        assert d.total == pytest.approx(value) == pytest.approx(agent.value("Root", s))
        assert d.primitive_value == agent.tables.v.get((d.primitive, agent.graph.primitives[d.primitive].key(s)),
                                                       agent.hparams.initial_value)


# -- persistence -------------------------------------------------------------------------------


def test_a_trained_agent_round_trips(tmp_path: Path, trained_maxq) -> None:
    agent, states = trained_maxq
    path = save_agent(agent, tmp_path / "policy.json.gz")
    loaded = load_maxq(path, memory_game_graph())
    assert loaded.tables == agent.tables and loaded.hparams == agent.hparams and loaded.seed == agent.seed
    assert [loaded.greedy_action(s) for s in states] == [agent.greedy_action(s) for s in states]
    meta = read_metadata(path)
    assert meta["graph_hash"] == memory_game_graph().graph_hash() and meta["algorithm"] == "maxq-q"
    assert meta["progress"]["episodes_trained"] == TRAIN_EPISODES


def test_a_file_trained_on_another_graph_is_refused(tmp_path: Path, trained_maxq) -> None:
    agent, _ = trained_maxq
    path = save_agent(agent, tmp_path / "policy.json.gz")
    other = other_graph()
    with pytest.raises(GraphMismatchError) as err:
        load_maxq(path, other)
    assert agent.graph_hash() in str(err.value) and other.graph_hash() in str(err.value)
    flat = FlatQAgent.for_env(MemoryGameAssistEnv(), SETTINGS.flat_hparams())
    with pytest.raises(AlgorithmMismatchError):
        load_maxq(save_agent(flat, tmp_path / "flat.json.gz"), memory_game_graph())
