"""Seeded random SIGKILLs under the supervisor (restart on): every service comes back.

Each round picks a service and a moment (seeded), SIGKILLs it, and waits (bounded) for a new
process with a fresh liveliness token. The second test does it during games with the learned
policy: after each kill the game goes on, and every per-user update deliberation acknowledged
(in a decision, or in an export through its ``users`` queryable) is still in its store.
Figures (kills survived, time back, updates lost) are printed.
"""

from __future__ import annotations

import json
import os
import random
import signal
import time

import pytest

from common import topics
from common.bus import QueryError
from common.messages.deliberation import GameRequest, UsersRequest

SEED = 11
KILLS = 8


def _kill_at_random(system, svc: str, rng: random.Random, back_within: float,
                    just_before=lambda: None) -> tuple[float, float, object]:
    """SIGKILL ``svc`` at a seeded moment 0-0.5 s on.

    Returns the kill's ``time.monotonic()``, the seconds until a new process's token is seen, and
    what ``just_before()`` (called right before the kill) returned.
    """
    at = time.monotonic() + rng.random() * 0.5
    system.wait_for(lambda: time.monotonic() >= at, 2, "the kill moment")
    old = system.supervisor.pid(svc)
    noted = just_before()
    os.kill(old, signal.SIGKILL)
    t0 = time.monotonic()
    system.wait_for(lambda: svc not in system.alive, 15, f"{svc}'s token to go")
    system.wait_for(lambda: (p := system.supervisor.pid(svc)) and p != old and svc in system.alive, back_within,
                    f"{svc} to come back")
    return t0, round(time.monotonic() - t0, 2), noted


def test_each_service_killed_at_random_comes_back_under_the_supervisor(system_factory, capsys) -> None:
    rng = random.Random(SEED)
    system = system_factory(restart=True).start()
    order = list(topics.SERVICES) + [rng.choice(topics.SERVICES) for _ in range(KILLS - len(topics.SERVICES))]
    rng.shuffle(order)
    back_s = []
    for svc in order:
        back_s.append(_kill_at_random(system, svc, rng, back_within=20)[1])
    assert set(topics.SERVICES) <= system.alive
    with capsys.disabled():
        print("\nkill figures:", json.dumps({"kills": len(order), "survived": len(back_s), "order": order,
                                             "back_s": back_s, "max_back_s": max(back_s)}))


ROBOT_SERVICES = ("vision", "speech", "physio", "deliberation", "actuation")
GAME_KILLS = 15  # each robot service three times
USER = "ines"


def _users(system, op: str):
    return system.bus.query(topics.DELIB_USERS_Q, system.robot, UsersRequest(op=op, user_id=USER), timeout=5)


def _acked(system) -> int:
    """The highest per-user update deliberation has acknowledged (published in a decision)."""
    return max((d.update_seq for d in system.messages(topics.DELIB_DECISION) if d.update_seq is not None), default=0)


@pytest.mark.timeout(240)
def test_sigkills_of_every_service_during_games_lose_no_acknowledged_update_and_the_game_goes_on(
        system_factory, maxq_env, capsys) -> None:
    """The simulated world (``sim``) is not killed: a new one would deal a new board mid-game."""
    rng = random.Random(SEED)
    system = system_factory(env=maxq_env, restart=True).start(
        record=(topics.DELIB_DECISION, topics.DELIB_GAME))
    order = [s for s in ROBOT_SERVICES for _ in range(GAME_KILLS // len(ROBOT_SERVICES))]
    rng.shuffle(order)

    def games(event: str) -> list:
        return [g for g in system.messages(topics.DELIB_GAME) if g.event == event]

    plays = 0

    def play() -> None:
        nonlocal plays
        started = len(games("started"))
        assert system.bus.query(topics.DELIB_GAME_Q, system.robot, GameRequest(op="start", user_id=USER)).ok
        plays += 1
        system.wait_for(lambda: len(games("started")) > started, 10, "the game to start")

    play()
    lost = checked = 0
    back_s, resumed_s = [], []
    for svc in order:
        # The game resumed after the previous kill: a new decision (a new acknowledged update).
        n = len(system.messages(topics.DELIB_DECISION))
        system.wait_for(lambda n=n: len(system.messages(topics.DELIB_DECISION)) > n or system.game_over(), 60,
                        "the game to go on")
        if system.game_over():
            play()  # the game ended between kills: the next kills land in the person's next game
        before = _users(system, "export").export  # what deliberation reports as stored: acknowledged too
        t0, back, acked = _kill_at_random(system, svc, rng, back_within=30,
                                          just_before=lambda: max(_acked(system), before["seq"]))
        back_s.append(back)
        after = system.wait_for(lambda: _export_or_none(system), 15, "deliberation to answer")
        # Every acknowledged update is in the store after the kill; a stored entry never vanishes,
        # and if nothing was committed since, the person's values are exactly as acknowledged.
        lost += max(0, acked - after["seq"])
        key = lambda e: (e["table"], e["node"], e["key"], e["child"])  # noqa: E731
        assert {key(e) for e in before["entries"]} <= {key(e) for e in after["entries"]}, svc
        if after["seq"] == before["seq"]:
            assert after["entries"] == before["entries"] and after["counters"] == before["counters"], svc
        checked += 1
        n = len(system.messages(topics.DELIB_DECISION))
        system.wait_for(lambda n=n: len(system.messages(topics.DELIB_DECISION)) > n or system.game_over(), 60,
                        f"the game to go on after {svc}")
        resumed_s.append(round(time.monotonic() - t0, 2))
    system.wait_for(system.game_over, 150, "the last game to end")
    final = _users(system, "export").export
    lost += max(0, _acked(system) - final["seq"])
    assert lost == 0
    # Every game played ended with all pairs found, by the stored counters (each game's end is
    # committed with them) and by every ended event recorded.
    assert final["counters"].get("games") == final["counters"].get("games_completed") == plays, final["counters"]
    assert {g.reason for g in games("ended")} <= {"all pairs found"}
    assert "resumed game" in system.logs("deliberation")
    with capsys.disabled():
        print("\nin-game kill figures:", json.dumps({
            "kills": len(order), "survived": checked, "order": order, "games": plays,
            "acknowledged_updates": _acked(system), "updates_lost": lost, "back_s": back_s,
            "max_back_s": max(back_s), "resumed_s": resumed_s, "max_resumed_s": max(resumed_s)}))


def _export_or_none(system):
    try:
        return _users(system, "export").export
    except QueryError:
        return None  # deliberation is still starting
