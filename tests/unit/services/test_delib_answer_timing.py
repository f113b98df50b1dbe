"""A yes or no counts as the answer to "did you say ...?" only if it was said after the robot
began to ask: the tail of a sentence split by a pause ("where is the other fish" ... "yes") is not
an answer to a question about what the recogniser made of its start."""

from __future__ import annotations

from common.messages.actuation import ActionStatus
from common.messages.speech import Hypothesis, Utterance
from tests.unit.services.test_delib_outcome_settle import Game

S = 1_000_000_000


def said(intent: str, conf: float, start_s: float, **slots: str) -> Utterance:
    words = intent.split() + list(slots.values())
    return Utterance(utterance_id=f"u{start_s}", start_ns=round(start_s * S), end_ns=round(start_s * S) + S // 2,
                     hypotheses=[Hypothesis(words=words, word_confidences=[conf] * len(words), confidence=conf,
                                            intent=intent, slots=slots)])


def asked(game: Game, at_s: float) -> str:
    """The robot asks its confirmation question; actuation reports it started at ``at_s``."""
    game.brain.utterance(said("localise", 0.4, 10.0, card="fish"))  # unsure: "did you say fish?"
    g = game.brain.game
    assert g is not None and g.busy_behaviour == "clarify.confirm"
    game.brain.action(ActionStatus(command_id=g.busy, status="started", t_ns=round(at_s * S)))
    return g.busy


def behaviours(game: Game) -> list[str]:
    return [d.behaviour for d in game.host.decisions()]


def test_a_yes_begun_before_the_question_is_not_its_answer() -> None:
    game = Game(outcome_settle_on_high=False)
    game.end_behaviour() if game.brain.game.busy else None
    question = asked(game, at_s=11.0)
    game.brain.utterance(said("yes", 0.9, 10.8))  # the rest of what they were saying
    game.brain.action(ActionStatus(command_id=question, status="completed", t_ns=12 * S))
    assert "help.localise" not in behaviours(game)
    assert game.brain.game.clarifier.awaiting_answer  # still waiting for the real answer
    assert game.host.counters["answers_before_question"] == 1
    game.brain.utterance(said("yes", 0.9, 12.5))  # the answer
    assert behaviours(game)[-1] == "help.localise"


def test_a_yes_after_the_question_began_is_its_answer() -> None:
    game = Game(outcome_settle_on_high=False)
    game.end_behaviour() if game.brain.game.busy else None
    question = asked(game, at_s=11.0)
    game.brain.action(ActionStatus(command_id=question, status="completed", t_ns=12 * S))
    game.brain.utterance(said("yes", 0.9, 12.2))
    assert behaviours(game)[-1] == "help.localise"
