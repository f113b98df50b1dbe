"""What deliberation holds in memory is what its store holds: through failed commits, a game's
end, a restart, a failed start and values learned on another task graph."""

from __future__ import annotations

from pathlib import Path

import pytest

from common.config import load_config
from common.messages.deliberation import GameRequest, PolicyRequest, UsersRequest
from common.service import ServeError
from services.deliberation.config import DeliberationConfig
from services.deliberation.learned import _key_text
from services.deliberation.service import DeliberationService
from services.deliberation.store import Entry, StoreError

ROBOTS = ("r1", "r2")


@pytest.fixture
def make(tmp_path: Path, stage1_policy: Path, monkeypatch: pytest.MonkeyPatch):
    for key, value in {"BRIAN_COMMON__DATA_DIR": str(tmp_path), "BRIAN_DELIBERATION__POLICY": "maxq",
                       "BRIAN_DELIBERATION__LEARNED__STAGE1_FILE": str(stage1_policy),
                       "BRIAN_DELIBERATION__STORE_FILE": str(tmp_path / "users.sqlite3"),
                       "BRIAN_DELIBERATION__ROBOTS": '["r1", "r2"]'}.items():
        monkeypatch.setenv(key, value)
    made: list[DeliberationService] = []

    def start() -> DeliberationService:
        """A deliberation process on the same store (the previous one closed first: a restart)."""
        for old in made:
            old.store.close()
        svc = DeliberationService(load_config(DeliberationConfig, "deliberation", profile="local"))
        svc.configure()
        svc.sent = []  # type: ignore[attr-defined]
        svc.publish = lambda topic, msg, corr=None, robot=None: svc.sent.append(msg)  # type: ignore[method-assign]
        svc.on_start()
        made.append(svc)
        return svc

    yield start
    for svc in made:
        svc.store.close()


def on(svc: DeliberationService, robot: str = "r1"):
    svc.current_robot = robot
    return svc.brains[robot]


def behaviour_ends(svc: DeliberationService, robot: str = "r1") -> None:
    b = on(svc, robot)
    if b.game is not None and b.game.busy is not None:
        b._action_lost(b.game.busy)  # what actuation's "completed" does, without the message


def play(svc: DeliberationService, user: str = "ann", robot: str = "r1", idles: int = 3) -> None:
    """Start a game and let the person idle through a few of the robot's behaviours."""
    on(svc, robot)
    svc.game_request(GameRequest(op="start", user_id=user), None)
    behaviour_ends(svc, robot)
    for _ in range(idles):
        behaviour_ends(svc, robot)
        on(svc, robot)._on_idle()
    behaviour_ends(svc, robot)


def in_memory(svc: DeliberationService, user: str) -> tuple[dict[tuple, float], set[tuple]]:
    """The person's values as the store would key them, and the keys where they differ from stage 1."""
    agent = svc.policy.cached_agent(user)
    assert agent is not None and svc.policy.stage1 is not None
    base = svc.policy.stage1.tables
    values: dict[tuple, float] = {}
    changed: set[tuple] = set()
    for name, table, ref in (("v", agent.tables.v, base.v), ("c", agent.tables.c, base.c),
                             ("ci", agent.tables.c_inside, base.c_inside)):
        for k, v in dict.items(table):
            node, key, child = (k[0], k[1], "") if name == "v" else k
            values[(name, node, _key_text(key), child)] = v
            if ref.get(k) != v:
                changed.add((name, node, _key_text(key), child))
    for name, table in (("r", agent.relief), ("rn", agent.relief_n)):
        for family, v in table.items():
            values[(name, "Root", "[]", family)] = v
            changed.add((name, "Root", "[]", family))
    return values, changed


def consistent(svc: DeliberationService, user: str) -> bool:
    """Every value held in memory that stage 1 does not give is stored, and every stored value is held."""
    values, changed = in_memory(svc, user)
    record = svc.store.load(user)
    assert record is not None
    kept = {(e.table, e.node, e.key, e.child): e.value for e in record.entries}
    return all(k in kept and kept[k] == values[k] for k in changed) and all(
        values.get(k) == v for k, v in kept.items())


def test_ending_a_game_and_clearing_it_are_one_commit(make) -> None:
    svc = make()
    play(svc)
    # A kill between two transactions would leave a stopped game to come back, counted twice.
    svc.store.clear_game = lambda robot: pytest.fail("the end of a game is a second transaction")
    on(svc).request("stop", None)
    assert svc.store.active_game("r1") is None
    assert svc.store.load("ann").counters["games"] == 1


def test_a_failed_commit_leaves_memory_as_the_store_has_it(make) -> None:
    svc = make()
    play(svc, idles=2)
    brain = on(svc)
    real = svc.store.commit_update
    failures = 0
    for _ in range(6):
        def failing(*args, **kwargs):
            raise StoreError("users.sqlite3: commit failed: disk full")
        svc.store.commit_update = failing  # type: ignore[method-assign]
        with pytest.raises(StoreError):
            brain._on_idle()
        failures += 1
        svc.store.commit_update = real  # type: ignore[method-assign]
        snap = svc.store.active_game("r1")
        g = brain.game
        assert g is not None and g.interactions == snap["interactions"]  # nothing was said
        assert brain.last_primitive == snap["last_primitive"]
        assert svc.policy._active["r1"].last_primitive == brain.last_primitive
        assert consistent(svc, "ann")  # no value the store does not hold
        brain._on_idle()  # the next decision commits, and learns from what was really done
        behaviour_ends(svc)
        assert consistent(svc, "ann")
    assert failures == 6
    assert sum(type(m).__name__ == "BehaviourCommand" for m in svc.sent) == svc.store.load("ann").counters[
        "interactions"]


def test_a_failed_end_of_game_keeps_the_game_and_its_values(make) -> None:
    svc = make()
    play(svc)
    real = svc.store.commit_update

    def failing(*args, **kwargs):
        raise StoreError("users.sqlite3: commit failed: disk full")
    svc.store.commit_update = failing  # type: ignore[method-assign]
    with pytest.raises(StoreError):
        on(svc).request("stop", None)
    svc.store.commit_update = real  # type: ignore[method-assign]
    assert on(svc).game is not None and "r1" in svc.policy._active
    assert consistent(svc, "ann")
    on(svc).request("stop", None)  # the store is back: the game ends as asked
    assert on(svc).game is None and svc.store.active_game("r1") is None
    assert consistent(svc, "ann")


def test_a_resumed_game_gives_the_policy_the_robots_last_line(make) -> None:
    svc = make()
    play(svc)
    last = on(svc).last_primitive
    assert last is not None
    svc2 = make()  # a restart
    assert on(svc2).game is not None
    assert svc2.policy._active["r1"].last_primitive == last
    seen: list[tuple] = []
    observe = svc2.policy.observation
    svc2.policy.observation = lambda s, lp: seen.append(observe(s, lp)) or seen[-1]  # type: ignore[method-assign]
    on(svc2)._on_idle()
    from services.deliberation.task.spaces import START
    assert seen and seen[0][0] != START  # not "the game has just started"


def test_a_start_whose_greeting_cannot_be_committed_leaves_the_policy_with_nobody_in_play(make) -> None:
    svc = make()
    svc.store.commit_update(
        "ann", [Entry("c", "Root", "[1,2,0,true]", "Help", 99.0)], {"games": 1}, graph_hash=svc.policy.graph_hash)
    real = svc.store.commit_update

    def failing(*args, **kwargs):
        raise StoreError("users.sqlite3: commit failed: disk full")
    svc.store.commit_update = failing  # type: ignore[method-assign]
    with pytest.raises(StoreError):
        on(svc).request("start", "ann")
    svc.store.commit_update = real  # type: ignore[method-assign]
    assert "r1" not in svc.policy._active
    assert svc.users_request(UsersRequest(op="delete", user_id="ann"), None).ok
    reply = svc.policy_request(PolicyRequest(user_id="ann", state={"human_act": "flip", "face_up": 2}), None)
    assert not reply.personal  # deleted means deleted, in memory too


def test_values_learned_on_another_task_graph_are_neither_used_nor_relabelled(make) -> None:
    svc = make()
    svc.store.commit_update("ann", [Entry("c", "Root", "[3]", "Help", 500.0)], {"games": 4}, graph_hash="0ld-graph")
    reply = svc.policy_request(PolicyRequest(user_id="ann", state={"human_act": "flip", "face_up": 2}), None)
    assert not reply.personal  # answered from stage 1, not from another graph's values
    play(svc)
    record = svc.store.load("ann")
    assert record.graph_hash == "0ld-graph"  # still says what the values are
    assert [(e.node, e.key, e.child, e.value) for e in record.entries] == [("Root", "[3]", "Help", 500.0)]
    assert any("0ld-graph" in n for n in svc.status_notes())
    assert record.counters["interactions"] > 0  # the game was played (with stage 1, learning nothing)


def test_one_person_cannot_play_on_two_robots_at_once(make) -> None:
    svc = make()
    on(svc, "r1").request("start", "ann")
    on(svc, "r2")
    with pytest.raises(ServeError) as err:
        svc.game_request(GameRequest(op="start", user_id="ann"), None)
    assert err.value.code == "busy" and "r1" in str(err.value)
    svc.game_request(GameRequest(op="start", user_id="bob"), None)  # someone else may


def test_a_game_is_stored_before_its_start_is_announced(make) -> None:
    svc = make()
    stored_when_announced = []

    def publish(topic, msg, corr=None, robot=None):
        if type(msg).__name__ == "GameEvent" and msg.event == "started":
            stored_when_announced.append(svc.store.active_game("r1"))
    svc.publish = publish  # type: ignore[method-assign]
    on(svc).request("start", "ann")
    (snap,) = stored_when_announced
    assert snap is not None and snap["user_id"] == "ann"  # a kill now resumes the game announced


def test_a_game_killed_before_its_greeting_greets_after_the_restart(make) -> None:
    svc = make()
    real = svc.store.commit_update
    calls = []

    def killed_at_greeting(*args, **kwargs):
        calls.append(1)
        if len(calls) == 2:
            raise KeyboardInterrupt  # stands for SIGKILL: nothing after this runs
        return real(*args, **kwargs)
    svc.store.commit_update = killed_at_greeting  # type: ignore[method-assign]
    with pytest.raises(KeyboardInterrupt):
        on(svc).request("start", "ann")
    svc2 = make()  # the restart
    g = on(svc2).game
    assert g is not None and g.user_id == "ann"
    assert [type(m).__name__ for m in svc2.sent if type(m).__name__ == "BehaviourCommand"]
    assert svc2.sent[-1].behaviour == "greet"


def test_a_new_persons_start_whose_greeting_fails_leaves_them_unknown(make) -> None:
    svc = make()
    real = svc.store.commit_update
    calls = []

    def second_fails(*args, **kwargs):  # the game is stored (and the person made), then the greeting fails
        calls.append(1)
        if len(calls) == 2:
            raise StoreError("users.sqlite3: commit failed: disk full")
        return real(*args, **kwargs)
    svc.store.commit_update = second_fails  # type: ignore[method-assign]
    with pytest.raises(StoreError):
        on(svc).request("start", "zed")
    assert svc.store.load("zed") is None and svc.store.active_game("r1") is None


def test_anonymous_games_may_run_on_two_robots_at_once(make) -> None:
    svc = make()
    on(svc, "r1")
    svc.game_request(GameRequest(op="start"), None)
    on(svc, "r2")
    assert svc.game_request(GameRequest(op="start"), None).ok  # guests are not one person


def test_each_robots_anonymous_player_learns_into_values_of_its_own(make) -> None:
    """Two anonymous games at once must not share one set of values: a refused commit on one
    robot would undo the other's learning in memory, and both would learn into one table."""
    svc = make()
    play(svc, user=None, robot="r1")  # type: ignore[arg-type]
    play(svc, user=None, robot="r2")  # type: ignore[arg-type]
    g1, g2 = on(svc, "r1").game, on(svc, "r2").game
    assert g1 is not None and g2 is not None
    assert (g1.user_id, g2.user_id) == ("guest@r1", "guest@r2")
    assert svc.policy.cached_agent("guest@r1") is not svc.policy.cached_agent("guest@r2")
    started = [m for m in svc.sent if getattr(m, "event", None) == "started"]
    assert [m.user_id for m in started] == ["guest@r1", "guest@r2"]
    for robot in ("r1", "r2"):
        on(svc, robot)
        svc.game_request(GameRequest(op="stop"), None)
    listed = {u["user_id"] for u in svc.users_request(UsersRequest(op="list"), None).users}
    assert {"guest@r1", "guest@r2"} <= listed and "guest" not in listed


def test_no_one_can_start_a_game_as_a_robots_guest_by_name(make) -> None:
    """``guest@ROBOT`` is that robot's anonymous player: a named start as it would make two games
    learn into one set of values (named on one robot, anonymous on the other)."""
    svc = make()
    on(svc, "r1")
    with pytest.raises(ServeError, match="guest@") as err:
        svc.game_request(GameRequest(op="start", user_id="guest@r2"), None)
    assert err.value.code == "invalid"
    assert on(svc, "r1").game is None
    on(svc, "r2")
    assert svc.game_request(GameRequest(op="start"), None).ok
    assert svc.game_request(GameRequest(op="state"), None).active
