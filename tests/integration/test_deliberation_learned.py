"""Deliberation with the learned policy: on-line updates committed before acting, queryables, crashes."""

from __future__ import annotations

import os
import random
import signal

import pytest

from common import topics
from common.bus import QueryError
from common.messages.deliberation import GameRequest, PolicyRequest, UsersRequest

RECORD = (topics.DELIB_DECISION, topics.DELIB_GAME, topics.VISION_EVENTS, topics.DELIB_BEHAVIOUR)


def users(system, op: str, user_id: str | None = None):
    return system.bus.query(topics.DELIB_USERS_Q, system.robot, UsersRequest(op=op, user_id=user_id), timeout=5)


def test_a_game_with_the_learned_policy_stores_the_persons_values_and_answers_policy_queries(
        system_factory, maxq_env) -> None:
    system = system_factory(env=maxq_env).start(record=RECORD)
    system.bus.query(topics.DELIB_GAME_Q, system.robot, GameRequest(op="start", user_id="erin"))
    ended = system.wait_message(topics.DELIB_GAME, lambda m: m.event == "ended", timeout=120)
    assert ended.reason == "all pairs found"

    decisions = system.messages(topics.DELIB_DECISION)
    assert any(d.policy == "maxq" for d in decisions)
    seqs = [d.update_seq for d in decisions]
    assert all(s is not None for s in seqs) and seqs == sorted(seqs) and len(set(seqs)) == len(seqs)
    assert any(d.reward is not None for d in decisions if d.policy == "maxq")

    listed = {u["user_id"]: u for u in users(system, "list").users}
    assert "erin" in listed
    export = users(system, "export", "erin").export
    assert export and export["seq"] >= seqs[-1]

    state = {"human_act": "flip", "face_up": 2, "match": 1, "user_state": "excited"}
    reply = system.bus.query(topics.DELIB_POLICY_Q, system.robot, PolicyRequest(user_id="erin", state=state))
    assert reply.policy == "maxq" and reply.personal and reply.path[0] == "Root"
    assert reply.behaviour in ("celebrate", "instruct.remove_pair") and reply.emotion == "happy"
    assert reply.values
    with pytest.raises(QueryError) as bad:
        system.bus.query(topics.DELIB_POLICY_Q, system.robot, PolicyRequest(state={"face_up": 7}))
    assert bad.value.code == "invalid" and "face_up" in str(bad.value)

    assert users(system, "reset", "erin").ok
    assert users(system, "delete", "erin").ok
    assert "erin" not in {u["user_id"] for u in users(system, "list").users}
    assert users(system, "export", "erin").ok is False


def test_sigkill_of_deliberation_at_random_moments_loses_no_acknowledged_update_and_the_game_goes_on(
        system_factory, maxq_env) -> None:
    system = system_factory(env=maxq_env, restart=True).start(record=RECORD)
    system.bus.query(topics.DELIB_GAME_Q, system.robot, GameRequest(op="start", user_id="frank"))
    rng = random.Random(11)
    kills = sorted(rng.sample(range(2, 18), 6))
    done = []

    for at in kills:
        system.wait_for(lambda at=at: len(system.messages(topics.DELIB_DECISION)) >= at or system.game_over(), 90,
                        f"decision {at}")
        if system.game_over():
            break
        done.append(at)
        pid = system.supervisor.pid("deliberation")
        os.kill(pid, signal.SIGKILL)
        system.wait_for(lambda pid=pid: system.supervisor.pid("deliberation") not in (None, pid)
                        and "deliberation" in system.alive, 30, "deliberation restarted")
    assert len(done) >= 3, f"only {len(done)} kills happened before the game ended"
    system.wait_for(system.game_over, 150, "the game to end")
    stats = users(system, "export", "frank").export["counters"]
    assert stats.get("games_completed") == 1, stats
    # Each decision acknowledges the commit it follows. A commit lost in a kill would hand its
    # sequence number out again after the restart, so across every restart they only grow.
    acknowledged = [d.update_seq for d in system.messages(topics.DELIB_DECISION) if d.update_seq is not None]
    assert all(a < b for a, b in zip(acknowledged, acknowledged[1:])), acknowledged
    export = users(system, "export", "frank").export
    assert export["seq"] >= acknowledged[-1]
    assert "resumed game" in system.logs("deliberation")


def test_one_deliberation_serves_several_robots_each_with_its_own_game(system_factory) -> None:
    system = system_factory(services=["deliberation"], env={"BRIAN_DELIBERATION__ROBOTS": '["test", "annex"]'})
    system.start(record=(topics.DELIB_BEHAVIOUR,))
    a = system.bus.query(topics.DELIB_GAME_Q, "test", GameRequest(op="start", user_id="gina"))
    b_state = system.bus.query(topics.DELIB_GAME_Q, "annex", GameRequest(op="state"))
    assert a.ok and b_state.active is False
    b = system.bus.query(topics.DELIB_GAME_Q, "annex", GameRequest(op="start", user_id="hugo"))
    assert b.ok and b.game_id != a.game_id
    for robot in ("test", "annex"):
        reply = system.bus.query(topics.DELIB_POLICY_Q, robot, PolicyRequest(state={"human_act": "idle"}))
        assert reply.behaviour.startswith("instruct")
    assert system.wait_message(topics.DELIB_BEHAVIOUR, lambda m: m.game_id == a.game_id)
    assert len(system.bus.alive("brian/annex/alive/*")) == 1
