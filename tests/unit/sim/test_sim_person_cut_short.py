"""A robot line cut short: the person hears the robot stop and takes their turn from then on.

Each test plays two identically seeded people through the same robot line; only one of them
hears it stop early, so any difference between them is the stop's doing.
"""

from __future__ import annotations

import pytest

from common.sim import RobotAct
from services.sim.service import SimService

QUIET = {"idle_prob": 0.0, "break_prob": 0.0, "done_prob": 0.0, "help_question_prob": 0.0,
         "help_stress_gain": 0.0, "help_stuck_prob": 0.0}
ASKS = {"help_question_prob": 1.0, "idle_prob": 0.0, "break_prob": 0.0, "done_prob": 0.0}


def _twins(make_person, **changes):
    return make_person(seed=3, **changes), make_person(seed=3, **changes)


def _first_say(until, person, after: float):
    return until(person, lambda a: a.kind == "say" and a.t > after)[-1]


def test_an_answer_counted_from_the_end_of_the_question_comes_as_much_earlier_as_it_was_cut(
        make_person, until) -> None:
    (cut, _), (whole, _) = _twins(make_person, **QUIET)
    for person in (cut, whole):
        person.hear(RobotAct("clarify.confirm", intent="recall"), 10.0, 8.0)
    cut.robot_stopped(12.0)
    a, b = _first_say(until, cut, 10.0), _first_say(until, whole, 10.0)
    assert a.utterance.intent == b.utterance.intent
    assert b.t - a.t == pytest.approx(6.0)
    assert a.t > 12.0


def test_a_question_held_back_while_the_robot_talked_is_asked_a_turn_gap_after_it_stops(
        make_person, until) -> None:
    (cut, _), (whole, _) = _twins(make_person, up=(0,), **ASKS)
    due = cut.next_due()
    assert due is not None and due == whole.next_due()
    start = due - 1.0  # a long line begins just before the person means to ask
    for person in (cut, whole):
        person.hear(RobotAct("encourage", text="You are doing well."), start, 20.0)
        assert person.step(due + 0.5) == []  # held back: the robot is talking
    cut.robot_stopped(due + 0.5)
    gap = cut.profile.turn_gap_s
    asked_cut, asked_whole = _first_say(until, cut, start), _first_say(until, whole, start)
    assert asked_cut.utterance.intent == asked_whole.utterance.intent
    assert asked_cut.t == pytest.approx(due + 0.5 + gap)
    assert asked_whole.t == pytest.approx(start + 20.0 + gap)


def test_a_stop_after_the_line_has_ended_changes_nothing(make_person, until) -> None:
    (cut, _), (whole, _) = _twins(make_person, **QUIET)
    for person in (cut, whole):
        person.hear(RobotAct("clarify.confirm", intent="recall"), 10.0, 3.0)
    cut.robot_stopped(13.5)
    assert _first_say(until, cut, 10.0) == _first_say(until, whole, 10.0)


def test_what_the_person_meant_to_do_anyway_is_not_moved(make_person, until) -> None:
    (cut, _), (whole, _) = _twins(make_person, **QUIET)
    due = cut.next_due()  # the first flip, planned before the robot said anything
    for person in (cut, whole):
        person.hear(RobotAct("encourage", text="Take your time."), due - 2.0, 10.0)
    cut.robot_stopped(due - 1.0)
    assert cut.next_due() == whole.next_due() == due
    moved = [until(p, lambda a: a.kind == "move")[-1] for p in (cut, whole)]
    assert moved[0] == moved[1]


def test_a_move_due_after_a_short_line_the_person_did_not_time_from_it_stays(make_person, until) -> None:
    (cut, _), (whole, _) = _twins(make_person, **QUIET)
    due = cut.next_due()
    for person in (cut, whole):
        person.hear(RobotAct("encourage", text="Good."), due - 1.0, 0.5)  # ends before the flip
    cut.robot_stopped(due - 0.8)
    assert cut.next_due() == whole.next_due() == due


def test_an_answer_held_back_by_a_second_line_comes_a_turn_gap_after_that_line_is_cut(
        make_person, until) -> None:
    (cut, _), (whole, _) = _twins(make_person, **QUIET)
    for person in (cut, whole):
        person.hear(RobotAct("clarify.confirm", intent="recall"), 10.0, 2.0)
    answer_due = cut.next_due()
    assert answer_due is not None and answer_due > 12.0
    for person in (cut, whole):  # a long line begins before the answer is said
        person.hear(RobotAct("encourage", text="Take your time, there is no hurry."), 12.0, 20.0)
        assert [a for a in person.step(answer_due + 0.1) if a.kind == "say"] == []  # held back
    cut.robot_stopped(answer_due + 1.0)
    gap = cut.profile.turn_gap_s
    assert _first_say(until, cut, 10.0).t == pytest.approx(answer_due + 1.0 + gap)
    assert _first_say(until, whole, 10.0).t == pytest.approx(32.0 + gap)


def test_a_cut_greeting_never_brings_the_first_move_before_its_time_without_one(make_person, until) -> None:
    for seed in range(10):
        plain, _ = make_person(seed=seed, **QUIET)
        cut, _ = make_person(seed=seed, **QUIET)
        cut.hear(RobotAct("greet", text="Hi, my name is Brian."), 0.0, 8.0)
        cut.robot_stopped(0.5)
        first = [until(p, lambda a: a.kind == "move")[-1].t for p in (plain, cut)]
        assert first[1] >= first[0]


def test_a_stop_from_before_the_line_began_does_not_cut_it(make_person, until) -> None:
    (cut, _), (whole, _) = _twins(make_person, **QUIET)
    for person in (cut, whole):
        person.hear(RobotAct("clarify.confirm", intent="recall"), 10.0, 8.0)
    cut.robot_stopped(5.0)  # a report about an earlier line, arriving late
    assert _first_say(until, cut, 10.0) == _first_say(until, whole, 10.0)


# -- the sim service tells the person -----------------------------------------------------------
class _Ear:
    def __init__(self) -> None:
        self.heard: list[tuple[str, float]] = []
        self.stopped: list[float] = []
        self.stepped: list[float] = []

    def hear(self, act, now: float, duration: float) -> None:
        self.heard.append((act.behaviour, duration))

    def robot_stopped(self, now: float) -> None:
        self.stopped.append(now)

    def step(self, now: float) -> list:
        self.stepped.append(now)
        return []

    def next_due(self) -> None:
        return None


@pytest.fixture
def sim(monkeypatch: pytest.MonkeyPatch, tmp_path) -> SimService:
    from common.config import load_config
    from services.sim.config import SimConfig

    monkeypatch.setenv("BRIAN_COMMON__DATA_DIR", str(tmp_path))
    svc = SimService(load_config(SimConfig, "sim", profile="local"))
    svc.configure()
    svc.person = _Ear()  # type: ignore[assignment]
    svc.playing = True
    monkeypatch.setattr(svc, "_truth", lambda force=False: None)
    return svc


def _status(command_id: str, status: str, duration: float | None = None):
    from common.messages.actuation import ActionStatus

    return ActionStatus(command_id=command_id, status=status, behaviour="instruct.flip_back",
                        utterance="Turn them back.", t_ns=1, duration_s=duration)


@pytest.mark.parametrize("end", ["interrupted", "failed"])
def test_the_sim_tells_the_person_when_the_line_they_hear_is_cut_short(sim: SimService, end: str) -> None:
    sim.robot_action(_status("c1", "started", 4.0), None)
    sim.robot_action(_status("c1", end, 1.5), None)
    assert sim.person.heard == [("instruct.flip_back", 4.0)]
    assert len(sim.person.stopped) == 1
    assert len(sim.person.stepped) == 2  # after the start, and after the stop: the person's plans moved


@pytest.mark.parametrize("other", [
    [("c2", "interrupted")],  # a queued command dropped before it was said
    [("c1", "completed"), ("c1", "interrupted")],  # a late report for a line that ended
])
def test_the_end_of_a_line_the_person_is_not_hearing_is_not_a_stop(sim: SimService, other) -> None:
    sim.robot_action(_status("c1", "started", 4.0), None)
    for cid, status in other:
        sim.robot_action(_status(cid, status, 1.0), None)
    assert sim.person.stopped == []
