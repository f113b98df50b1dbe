"""A restart carries on with what was waiting: a round's held reaction, a question queued behind a behaviour."""

from __future__ import annotations

from common.clock import WorldClock
from services.deliberation.brain import RobotBrain
from services.deliberation.clarification import Request
from services.deliberation.policy import Situation
from tests.harness.brain_host import Host
from tests.unit.services.test_delib_outcome_settle import TIME_SCALE, Game


def saved_games(game: Game) -> list[dict]:
    """Every game snapshot the brain committed, in order."""
    saved: list[dict] = []
    game.host.commit = lambda user, updates, counters, snap, end=False: saved.append(snap) or 0  # type: ignore[method-assign]
    return saved


def restarted(snap: dict) -> tuple[RobotBrain, Host]:
    host = Host(clock=WorldClock(TIME_SCALE), outcome_settle_on_high=False)
    brain = RobotBrain(host, "r1")  # type: ignore[arg-type]
    brain.resume(snap)
    return brain, host


def test_a_held_round_reaction_is_committed_and_held_again_after_a_restart() -> None:
    game = Game(outcome_settle_on_high=False)
    saved = saved_games(game)
    game.mismatch()  # held for the heart: committed with the game
    assert saved and saved[-1]["held"] == "round_mismatched"
    brain, host = restarted(saved[-1])  # the process died during the wait
    assert brain._held.trigger == "round_mismatched" and host.settle_timers()
    host.settle_timers()[0].fn()
    (reaction,) = [d for d in host.decisions() if d.trigger == "round_mismatched"]
    assert reaction.behaviour == "instruct.flip_back"  # the rule's answer to a calm mismatch


def test_a_question_queued_behind_a_behaviour_is_committed_and_answered_after_a_restart() -> None:
    game = Game(outcome_settle_on_high=False)
    saved = saved_games(game)
    game.brain._on_idle()  # the robot speaks...
    question = Request("recall", (("cell", "B2"),), 0.9)
    game.brain._submit(game.brain._make_situation("request", question, "ask_recall"))  # ...and is asked
    assert saved[-1]["pending"]["trigger"] == "request"
    brain, host = restarted(saved[-1])
    (answer,) = host.decisions()
    assert (answer.trigger, answer.behaviour) == ("request", "help.recall")


def test_a_saved_game_without_anything_waiting_resumes_as_before() -> None:
    game = Game(outcome_settle_on_high=False)
    saved = saved_games(game)
    game.brain._on_idle()
    brain, host = restarted(saved[-1])
    assert brain._held.trigger is None and host.decisions() == []
    g = brain.game
    assert g is not None and g.pending is None


def test_the_waiting_situation_round_trips_with_its_round() -> None:
    from services.deliberation.brain import _unwaiting, _waiting

    s = Situation("removed", 0, False, "excited", after_round="round_matched", human_act="remove")
    assert _unwaiting(_waiting(s)) == ("removed", None, "remove", "round_matched")


def test_the_cards_of_a_finished_round_stay_out_of_the_next_after_a_restart() -> None:
    game = Game(outcome_settle_on_high=False)
    saved = saved_games(game)
    game.mismatch()  # cells 0 and 1: a round that is over
    assert sorted(saved[-1]["view"]["settled"]) == [0, 1]
    brain, _ = restarted(saved[-1])
    assert brain.game is not None and brain.game.view.settled == {0, 1}
    assert sorted(brain.game.view.last_round) == [0, 1] and sorted(brain.game.view.face_up) == [0, 1]
    old = dict(saved[-1])
    old["view"] = {k: v for k, v in old["view"].items() if k != "settled"}  # saved by an older version
    brain, _ = restarted(old)
    assert brain.game is not None and brain.game.view.settled == set()
