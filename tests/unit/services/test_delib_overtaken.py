"""A behaviour runs until actuation reports it ended, or until the person does what it asks.

An instruction the person carries out while it is still being performed (it was decided just
before their act, so it is spoken just after it) is cut short and the act answered at once;
anything else the robot is saying is never cut off: what the person did waits for it.
"""

from __future__ import annotations

from common import topics
from common.messages.actuation import ActionStatus
from services.deliberation.policy import Choice
from tests.unit.services.test_delib_outcome_settle import Game


def commands(game: Game) -> list:
    return [m for topic, m in game.host.published if topic == topics.DELIB_BEHAVIOUR]


def stops(game: Game) -> list:
    return [m for topic, m in game.host.published if topic == topics.DELIB_STOP]


def calm_mismatch_instructed() -> Game:
    """A calm person's mismatch: the rule policy's reaction is the flip-back instruction."""
    game = Game(outcome_settle_on_high=False)
    game.mismatch()
    game.host.settle_timers()[0].fn()
    assert commands(game)[-1].behaviour == "instruct.flip_back"
    return game


def test_turning_the_cards_back_during_the_flip_back_instruction_cuts_it_short() -> None:
    game = calm_mismatch_instructed()
    instruction = game.brain.game.busy  # type: ignore[union-attr]
    game.back(0, 1)
    # Nothing more to say to a calm person who turned them back (the rule policy), so the
    # instruction is stopped rather than superseded.
    (stop,) = stops(game)
    assert stop.command_id == instruction  # that instruction alone, not the emergency stop
    assert game.host.counters["instructions_overtaken"] == 1
    g = game.brain.game
    assert g is not None and g.pending is None  # answered, not queued behind the instruction
    game.brain.action(ActionStatus(command_id=instruction, status="interrupted", t_ns=0))
    assert g.busy is None  # free again once actuation reports the instruction ended


def test_the_overtaking_act_knows_the_round_the_instruction_answered() -> None:
    game = calm_mismatch_instructed()
    seen = []
    game.host.policy.choose = lambda s: seen.append(s) or Choice("encourage")  # type: ignore[method-assign]
    game.back(0, 1)
    assert [(s.trigger, s.after_round) for s in seen] == [("flipped_back", "round_mismatched")]
    new = commands(game)[-1]
    assert new.behaviour == "encourage" and new.urgent  # supersedes the instruction at once
    assert stops(game) == []
    assert game.brain.game.busy == new.command_id  # type: ignore[union-attr]
    old = commands(game)[-2].command_id
    game.brain.action(ActionStatus(command_id=old, status="interrupted", t_ns=0))
    assert game.brain.game.busy == new.command_id  # type: ignore[union-attr]  # the old one's end is not the new one's


def test_what_the_person_does_during_praise_waits_for_it() -> None:
    game = Game(outcome_settle_on_high=False)
    game.flip(0)
    game.flip(2)  # a match
    game.host.settle_timers()[0].fn()
    praise = commands(game)[-1]
    assert praise.behaviour == "celebrate"
    game.states[0] = game.states[2] = "empty"
    game._event("pair_removed", [0, 2])
    g = game.brain.game
    assert g is not None and g.busy == praise.command_id and g.pending is not None  # queued
    assert stops(game) == [] and commands(game)[-1] is praise
    assert game.host.counters["instructions_overtaken"] == 0


def test_an_act_the_instruction_does_not_ask_for_waits() -> None:
    game = Game(outcome_settle_on_high=False)
    game.host.policy.choose = lambda s: Choice("instruct.remove_pair")  # type: ignore[method-assign]
    game.flip(0)
    game.flip(2)  # a match...
    game.host.settle_timers()[0].fn()
    before = len(commands(game))
    game.back(0, 2)  # ...turned back rather than taken: not what the instruction asks
    g = game.brain.game
    assert g is not None and g.pending is not None and g.pending.trigger == "flipped_back"
    assert stops(game) == [] and len(commands(game)) == before


def test_a_round_reaction_cuts_short_the_instruction_to_turn_the_second_card() -> None:
    game = Game(outcome_settle_on_high=False)
    game.flip(0)
    game.brain._on_idle()  # the person waits: "now turn over a second card"
    assert commands(game)[-1].behaviour == "instruct.flip_second"
    instruction = commands(game)[-1]
    game.flip(1)  # done: the instruction is cut short at once
    assert [m.command_id for m in stops(game)] == [instruction.command_id]
    game.brain.action(ActionStatus(command_id=instruction.command_id, status="interrupted", t_ns=0))
    game.heart("high")
    game.host.settle_timers()[0].fn()
    (reaction,) = game.reactions()
    assert reaction.user_state == "stressed"


def test_the_closing_line_cuts_short_the_instruction_to_take_the_last_pair() -> None:
    game = Game(outcome_settle_on_high=False)
    game.host.policy.choose = lambda s: Choice("instruct.remove_pair")  # type: ignore[method-assign]
    game.leave_one_pair()
    game.flip(0)
    game.flip(2)
    game.host.settle_timers()[0].fn()
    assert commands(game)[-1].behaviour == "instruct.remove_pair"
    game.states[0] = game.states[2] = "empty"
    game._event("pair_removed", [0, 2])
    close = commands(game)[-1]
    assert close.behaviour == "close" and close.urgent


def test_an_act_following_a_held_round_is_answered_knowing_the_round_once_the_instruction_is_cut() -> None:
    game = Game(outcome_settle_on_high=False)
    game.flip(0)
    game.brain._on_idle()  # "now turn over a second card"
    instruction = commands(game)[-1]
    assert instruction.behaviour == "instruct.flip_second"
    game.flip(2)  # they do (a match): the instruction is cut short; the reaction is held for the heart...
    game.brain.action(ActionStatus(command_id=instruction.command_id, status="interrupted", t_ns=0))
    game.states[0] = game.states[2] = "empty"
    game._event("pair_removed", [0, 2])  # ...and they take the pair before it is due
    assert game.host.counters["instructions_overtaken"] == 1
    answer = commands(game)[-1]
    assert answer is not instruction and answer.behaviour == "celebrate"  # the rule's, knowing the round


def test_what_waited_behind_an_overtaken_instruction_is_dropped_but_a_question_is_kept() -> None:
    from services.deliberation.policy import Situation

    game = calm_mismatch_instructed()
    g = game.brain.game
    assert g is not None
    g.pending = Situation("one_up", 1, False, "neutral")  # older than the act that overtakes
    game.back(0, 1)
    assert g.pending is None
    game = calm_mismatch_instructed()
    g = game.brain.game
    question = Situation("request", 2, False, "neutral")
    g.pending = question  # type: ignore[union-attr]
    game.back(0, 1)
    assert g.pending is question  # type: ignore[union-attr]


def test_turning_over_a_card_cuts_short_the_instruction_to_turn_over_a_card() -> None:
    game = Game(outcome_settle_on_high=False)
    game.brain._on_idle()  # nothing up, the person waits: "please turn over a card"
    instruction = commands(game)[-1]
    assert instruction.behaviour == "instruct.flip_cards"
    game.flip(0)
    (stop,) = stops(game)
    assert stop.command_id == instruction.command_id and len(commands(game)) == 2  # cut, nothing said yet
    game.flip(1)  # the round: it waits for actuation's report, as after any behaviour
    assert stops(game) == [stop] and game.host.counters["instructions_overtaken"] == 1
    game.brain.action(ActionStatus(command_id=instruction.command_id, status="interrupted", t_ns=0))
    game.host.settle_timers()[0].fn()
    assert game.reactions()  # and is answered once the robot is free


def test_an_instruction_decided_after_the_round_it_asks_for_is_cut_short_by_the_follow_up() -> None:
    game = Game(outcome_settle_on_high=False)
    rule = game.host.policy.choose
    game.flip(0)
    game.flip(2)  # a match, its reaction held; vision is late, so the robot still asks for the card:
    game.host.policy.choose = lambda s: Choice("instruct.flip_second") if s.trigger == "idle" else rule(s)  # type: ignore[method-assign]
    game.brain._on_idle()
    instruction = commands(game)[-1]
    assert instruction.behaviour == "instruct.flip_second"
    game.states[0] = game.states[2] = "empty"
    game._event("pair_removed", [0, 2])  # the pair taken: the round it asked for is long done
    answer = commands(game)[-1]
    assert answer.urgent and answer.behaviour == "celebrate"
    assert game.host.counters["instructions_overtaken"] == 1
