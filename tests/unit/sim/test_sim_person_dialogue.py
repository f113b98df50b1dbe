"""The person talking with the robot: questions, answers, clarifications, instructions."""

from __future__ import annotations

import pytest

from common.game import DEFAULT_FACE_NAMES, FlipBack, FlipUp, RemovePair
from common.sim import RobotAct

QUIET_PLAY = {"idle_prob": 0.0, "break_prob": 0.0, "done_prob": 0.0, "help_question_prob": 0.0,
              "help_stress_gain": 0.0, "help_stuck_prob": 0.0}
ASKS = {"help_question_prob": 1.0, "idle_prob": 0.0, "break_prob": 0.0, "done_prob": 0.0}


def _is_say(act) -> bool:
    return act.kind == "say"


def _is_move(act) -> bool:
    return act.kind == "move"


def _questions(make_person, until, intent: str | None = None, n: int = 60, **changes):
    """Persons with the A1 card up who have just asked a question (of ``intent``, if given)."""
    for seed in range(n):
        person, board = make_person(seed=seed, up=(0,), **{**ASKS, **changes})
        ask = until(person, _is_say)[-1]
        if intent is None or ask.utterance.intent == intent:
            yield person, board, ask


def test_a_localise_question_names_the_face_up_card_and_uses_the_answer(make_person, until) -> None:
    used = 0
    for person, board, ask in _questions(make_person, until, "localise"):
        face = board.faces[0]
        assert ask.utterance.slots == {"card": face}
        assert DEFAULT_FACE_NAMES[face] in ask.utterance.text
        assert person.waiting_for_robot and person.activity == "waiting_answer"
        partner = board.partner(0)
        person.hear(RobotAct("help.localise", cell=partner, face=face), ask.t + 1.0, 3.0)
        flip = until(person, _is_move)[-1]
        assert flip.move == FlipUp(partner)
        assert ask.t + 4.0 < flip.t < ask.t + 4.0 + person.profile.help_answer_timeout_s
        assert person.rounds[-1].source == "robot"
        assert isinstance(until(person, _is_move)[-1].move, RemovePair)
        used += 1
    assert used >= 5


def test_a_recall_answer_naming_the_partner_is_used(make_person, until) -> None:
    checked = 0
    for person, board, ask in _questions(make_person, until):
        partner = board.partner(0)
        person.hear(RobotAct("help.recall", cell=partner, face=board.faces[0]), ask.t + 1.0, 3.0)
        assert until(person, _is_move)[-1].move == FlipUp(partner)
        checked += 1
    assert checked > 20


def test_any_answer_ends_the_wait(make_person, until) -> None:
    for person, board, ask in _questions(make_person, until, "identify"):
        assert ask.utterance.slots == {"cell": 0}
        person.hear(RobotAct("help.identify", cell=0, face=board.faces[0]), ask.t + 1.0, 2.0)
        assert person.activity == "playing"
        flip = until(person, _is_move)[-1]
        assert flip.t < ask.t + person.profile.help_answer_timeout_s
        return
    pytest.fail("no identify question asked")


def test_an_unanswered_question_times_out_and_play_goes_on(make_person, until) -> None:
    person, _, ask = next(_questions(make_person, until))
    stress = person.stress_at(ask.t)
    flip = until(person, _is_move)[-1]
    assert flip.t >= ask.t + person.profile.help_answer_timeout_s
    assert person.stats.unanswered == 1
    assert person.stress_at(ask.t + person.profile.help_answer_timeout_s) > stress * 0.5


def _confirmation(utterance, right: bool) -> RobotAct:
    if right:
        return RobotAct(
            "clarify.confirm",
            cell=utterance.slots.get("cell"),
            face=utterance.slots.get("card"),
            intent=utterance.intent,
        )
    wrong = "help" if utterance.intent != "help" else "recall"
    return RobotAct("clarify.confirm", intent=wrong)


@pytest.mark.parametrize("accuracy", [0.95, 0.7])
def test_yes_no_answers_follow_answer_accuracy(make_person, until, accuracy: float) -> None:
    correct = total = 0
    for seed in range(300):
        for right in (True, False):
            person, _ = make_person(seed=seed, up=(0,), answer_accuracy=accuracy, **ASKS)
            ask = until(person, _is_say)[-1]
            person.hear(_confirmation(ask.utterance, right), ask.t + 0.5, 2.0)
            reply = until(person, _is_say)[-1]
            assert reply.utterance.intent in {"yes", "no"}
            assert reply.t > ask.t + 2.5, "the person answers after the robot has finished"
            correct += (reply.utterance.intent == "yes") == right
            total += 1
    assert correct / total == pytest.approx(accuracy, abs=0.06)


def test_a_confirmation_with_the_wrong_card_is_denied(make_person, until) -> None:
    for person, board, ask in _questions(make_person, until, "localise", answer_accuracy=1.0):
        wrong_face = (board.faces[0] + 1) % 8
        person.hear(
            RobotAct("clarify.confirm", face=wrong_face, intent="localise"), ask.t + 0.5, 2.0
        )
        assert until(person, _is_say)[-1].utterance.intent == "no"
        return
    pytest.fail("no localise question asked")


def test_a_confirmation_keeps_the_person_waiting_for_the_answer(make_person, until) -> None:
    person, _, ask = next(_questions(make_person, until, answer_accuracy=1.0))
    timeout = person.profile.help_answer_timeout_s
    person.hear(_confirmation(ask.utterance, True), ask.t + timeout - 1.0, 2.0)
    until(person, _is_say)
    assert person.activity == "waiting_answer"
    assert person.next_due() > ask.t + timeout + 1.0


def test_clarify_repeat_makes_the_person_say_the_question_again(make_person, until) -> None:
    person, _, ask = next(_questions(make_person, until))
    person.hear(RobotAct("clarify.repeat", text="Sorry, can you say that again?"), ask.t + 0.5, 2.0)
    again = until(person, _is_say)[-1]
    assert again.utterance.intent == ask.utterance.intent
    assert again.utterance.slots == ask.utterance.slots
    assert person.stats.repeats == 1


def test_the_person_does_not_start_talking_while_the_robot_talks(make_person, until) -> None:
    person, _ = make_person(seed=0, **ASKS)
    person.robot_speaking_until(20.0)
    ask = until(person, _is_say)[-1]
    assert ask.t >= 20.0 + person.profile.turn_gap_s
    person.hear(_confirmation(ask.utterance, True), ask.t + 0.5, 2.0)
    person.robot_speaking_until(ask.t + 10.0)
    assert until(person, _is_say)[-1].t >= ask.t + 10.0


def test_instruct_flip_back_hastens_turning_an_unmatched_pair_back(make_person, until) -> None:
    slow = {"look_time_s": {"median_s": 30.0, "sigma": 0.0}, "idle_prob": 0.0}

    def flip_back_time(instruct: bool) -> tuple[float, float]:
        person, _ = make_person(seed=1, **slow)
        second = until(person, lambda a: bool(person.rounds) and not person.rounds[-1].matched)[-1]
        if instruct:
            person.hear(RobotAct("instruct.flip_back"), second.t + 1.0, 2.0)
        back = until(person, _is_move)[-1]
        assert isinstance(back.move, FlipBack)
        return second.t, back.t

    t_second, t_instructed = flip_back_time(True)
    _, t_alone = flip_back_time(False)
    assert t_instructed < t_second + 8.0 < t_alone


def test_instruct_remove_pair_hastens_removing_a_match(make_person, until) -> None:
    person, _ = make_person(seed=1, remove_delay_s={"median_s": 30.0, "sigma": 0.0}, idle_prob=0.0)
    second = until(person, lambda a: bool(person.rounds) and person.rounds[-1].matched)[-1]
    person.hear(RobotAct("instruct.remove_pair"), second.t + 0.5, 2.0)
    removal = until(person, _is_move)[-1]
    assert isinstance(removal.move, RemovePair) and removal.t < second.t + 8.0


def test_an_instruction_that_does_not_apply_is_ignored(make_person, until) -> None:
    person, _ = make_person(seed=1, idle_prob=0.0)
    due = person.next_due()
    person.hear(RobotAct("instruct.remove_pair"), 0.1, 1.0)
    assert person.next_due() == due


def test_reengaging_ends_an_idle_spell(make_person, until) -> None:
    idle = {"idle_prob": 1.0, "idle_duration_s": {"median_s": 60.0, "sigma": 0.0}}
    person, _ = make_person(seed=0, **idle)
    assert person.activity == "idle"
    person.hear(RobotAct("instruct.reengage", text="Let's keep playing!"), 5.0, 2.0)
    assert until(person, _is_move)[-1].t < 12.0

    person, _ = make_person(seed=0, **idle)
    assert until(person, _is_move)[-1].t >= 60.0


def test_a_break_is_asked_for_and_ends_by_itself(make_person, until) -> None:
    person, _ = make_person(seed=0, break_prob=1.0, done_prob=0.0)
    ask = until(person, _is_say)[-1]
    assert ask.utterance.intent == "break"
    assert person.activity == "on_break"
    flip = until(person, _is_move)[-1]
    assert flip.t > ask.t + 10.0


def test_after_saying_done_the_person_carries_on_when_encouraged(make_person, until) -> None:
    person, _ = make_person(seed=0, done_prob=1.0)
    said = until(person, _is_say)[-1]
    assert said.utterance.intent == "done"
    assert person.waiting_for_robot and person.activity == "stopped"
    person.hear(RobotAct("encourage", text="You are doing great, let's finish!"), said.t + 1.0, 3.0)
    assert until(person, _is_move)[-1].t < said.t + 10.0

    person, _ = make_person(seed=0, done_prob=1.0)
    said = until(person, _is_say)[-1]
    assert until(person, _is_move)[-1].t >= said.t + person.profile.done_resume_s


def _play_with_robot(person, board, *, answers: bool) -> None:
    """A scripted robot: answers every question truthfully (if ``answers``), else stays silent."""
    while not board.is_over:
        due = person.next_due()
        for act in person.step(due):
            if (
                not answers
                or act.kind != "say"
                or act.utterance.intent not in {"localise", "recall"}
            ):
                continue
            slots = act.utterance.slots
            if act.utterance.intent == "localise":
                up = board.face_up[0]
                reply = RobotAct("help.localise", cell=board.partner(up), face=slots["card"])
            else:
                reply = RobotAct("help.recall", cell=slots["cell"], face=board.faces[slots["cell"]])
            person.hear(reply, act.t + 1.0, 3.0)


def test_a_robot_that_answers_questions_saves_mismatches(make_person) -> None:
    def mean_mismatches(answers: bool) -> float:
        total = 0
        for seed in range(30):
            person, board = make_person("relieved_by_help", seed, help_question_prob=0.3)
            _play_with_robot(person, board, answers=answers)
            total += person.stats.mismatches
        return total / 30

    assert mean_mismatches(True) < mean_mismatches(False) - 1.0


def test_being_told_where_a_taken_pair_was_never_makes_the_person_reach_for_it(make_person) -> None:
    from common.game import CellState

    for seed in range(40):
        person, board = make_person(seed=seed, **QUIET_PLAY)
        told = False
        while not board.is_over:
            due = person.next_due()
            assert due is not None
            acts = person.step(due)  # an illegal move would raise here
            if not told and any(isinstance(a.move, RemovePair) for a in acts if a.kind == "move"):
                for c in [i for i, st in enumerate(board.states) if st is CellState.REMOVED][:2]:
                    person.hear(RobotAct("help.recall", cell=c, face=board.faces[c]), person.clock, 1.0)
                told = True
        assert told
