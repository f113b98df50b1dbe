"""A person who said "I'm done" or "a break, please" answers "did you say ...?" about it: yes when
it is right (at their answer accuracy), and says it again when asked to repeat."""

from __future__ import annotations

import random

import pytest

from common.game import Board
from common.sim import RobotAct, SimulatedPerson, load_profile


def _said(person: SimulatedPerson, intent: str):
    t = 0.0
    while t < 2000:
        nxt = person.next_due()
        if nxt is None:
            return None, t
        t = nxt
        for a in person.step(t):
            if a.kind == "say" and a.utterance.intent == intent:
                return a, t
    return None, t


def _reply(person: SimulatedPerson, kinds: tuple[str, ...]):
    for _ in range(20):
        nxt = person.next_due()
        if nxt is None:
            return None
        for a in person.step(nxt):
            if a.kind == "say" and a.utterance.intent in kinds:
                return a.utterance.intent
    return None


@pytest.mark.parametrize("intent", ["done", "break"])
def test_a_right_confirmation_of_a_pause_is_mostly_answered_yes(intent: str) -> None:
    prof = load_profile("default")
    answers = []
    for seed in range(300):
        rng = random.Random(seed)
        person = SimulatedPerson(prof, Board.deal(rng), rng)
        said, t = _said(person, intent)
        if said is None:
            continue
        person.hear(RobotAct("clarify.confirm", intent=intent, text="I think you said ..."), t + 0.5, 3.0)
        answers.append(_reply(person, ("yes", "no")))
    assert len(answers) >= 20
    assert answers.count("yes") / len(answers) > 0.75, answers  # it said "no" nearly always


def test_a_pause_asked_to_be_repeated_is_said_again() -> None:
    prof = load_profile("default")
    for seed in range(300):
        rng = random.Random(seed)
        person = SimulatedPerson(prof, Board.deal(rng), rng)
        said, t = _said(person, "done")
        if said is None:
            continue
        person.hear(RobotAct("clarify.repeat", text="Sorry, could you say that again?"), t + 0.5, 2.0)
        assert _reply(person, ("done",)) == "done"
        return
    pytest.fail("no seed said it was done")
