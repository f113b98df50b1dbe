"""How deliberation follows a behaviour to its end when actuation's reports are not the usual ones.

A behaviour runs until actuation reports it ended. These are the other cases: the game is
stopped while the robot is talking, a line runs longer than the watchdog, actuation dies with the
line (or was gone when it was sent), and a line fails or is refused.
"""

from __future__ import annotations

import pytest

from common import topics
from common.messages.actuation import ActionStatus
from services.deliberation.config import DeliberationSettings
from services.deliberation.policy import Choice
from tests.unit.services.test_delib_clarification import hyp, utt
from tests.unit.services.test_delib_outcome_settle import TIME_SCALE, Game
from tests.unit.services.test_delib_overtaken import commands as _commands
from tests.unit.services.test_delib_overtaken import stops as _stops


def _busy(game: Game) -> str:
    g = game.brain.game
    assert g is not None and g.busy is not None
    return g.busy


def _talking() -> Game:
    game = Game()
    game.host.policy.choose = lambda s: Choice("encourage")  # type: ignore[method-assign]
    game.mismatch()
    game.host.settle_timers()[0].fn()
    assert _commands(game)[-1].behaviour == "encourage"
    return game


# -- a stopped game silences the robot -----------------------------------------------------------
def test_stopping_the_game_cuts_short_the_line_the_robot_is_saying() -> None:
    game = _talking()
    line = _busy(game)
    assert game.brain.request("stop", None).ok
    (stop,) = _stops(game)
    assert stop.command_id == line  # that line, back to rest: not the emergency stop
    ended = [m for topic, m in game.host.published if topic == topics.DELIB_GAME][-1]
    assert ended.event == "ended"


def test_stopping_a_game_while_the_robot_is_silent_sends_no_stop() -> None:
    game = _talking()
    game.end_behaviour()
    assert game.brain.request("stop", None).ok
    assert _stops(game) == []


# -- the watchdog follows the line's real length -------------------------------------------------
def test_a_line_longer_than_the_watchdog_is_not_given_up_while_it_is_being_said() -> None:
    game = _talking()
    line = _busy(game)
    watchdog = DeliberationSettings().action_watchdog_s
    game.brain.action(ActionStatus(command_id=line, status="started", t_ns=1, duration_s=watchdog + 10.0))
    timer = game.brain._watchdog
    assert timer is not None and not timer.cancelled
    assert timer.delay == pytest.approx((watchdog + 10.0 + watchdog) / TIME_SCALE)
    live = [t for t in game.host.timers if not t.cancelled and t.fn is timer.fn]
    assert live == [timer]  # the first watchdog was replaced, not left to fire


def test_a_line_whose_end_never_comes_is_still_given_up() -> None:
    game = _talking()
    line = _busy(game)
    game.brain.action(ActionStatus(command_id=line, status="started", t_ns=1, duration_s=3.0))
    game.brain._watchdog.fn()
    assert game.brain.game.busy is None
    assert game.host.counters["actions_lost"] == 1


# -- actuation dies with the line ----------------------------------------------------------------
def test_a_line_whose_actuation_died_is_given_up_as_soon_as_actuation_is_back() -> None:
    game = _talking()
    game.brain.actuation_changed(False)
    assert game.brain.game.busy is not None  # nothing to do until someone can say the next line
    game.brain.actuation_changed(True)
    assert game.brain.game.busy is None
    assert game.host.counters["actions_lost"] == 1


def test_a_line_sent_while_actuation_was_gone_is_given_up_when_it_appears() -> None:
    game = Game()
    game.host.policy.choose = lambda s: Choice("encourage")  # type: ignore[method-assign]
    game.brain.actuation_changed(False)  # gone, between two lines
    game.mismatch()
    game.host.settle_timers()[0].fn()
    sent = _busy(game)
    game.brain.actuation_changed(True)
    g = game.brain.game
    assert g is not None and g.busy != sent


def test_actuation_appearing_again_leaves_a_line_it_was_given_alone() -> None:
    game = _talking()  # sent while actuation was there: it has it
    line = _busy(game)
    game.brain.actuation_changed(True)
    assert _busy(game) == line
    assert game.host.counters["actions_lost"] == 0


# -- a line that fails or is refused -------------------------------------------------------------
@pytest.mark.parametrize("status", ["failed", "rejected"])
def test_a_question_that_was_never_said_does_not_wait_for_an_answer(status: str) -> None:
    game = Game()
    g = game.brain.game
    assert g is not None
    game.brain.utterance(utt(hyp("recall", 0.3, cell="a1")))  # unsure: the robot asks
    assert _commands(game)[-1].behaviour == "clarify.confirm" and g.clarifier.awaiting_answer
    question = _busy(game)
    game.brain.action(ActionStatus(command_id=question, status=status, t_ns=1))
    assert g.busy is None and g.question is None
    assert not g.clarifier.awaiting_answer  # the person never heard it: nothing to answer
    assert game.host.counters[f"actions_{status}"] == 1


def test_a_failed_line_that_asked_nothing_leaves_an_open_question_open() -> None:
    game = Game()
    g = game.brain.game
    assert g is not None
    game.brain.utterance(utt(hyp("recall", 0.3, cell="a1")))
    question = _busy(game)
    game.brain.action(ActionStatus(command_id=question, status="started", t_ns=1, duration_s=2.0))
    game.brain.action(ActionStatus(command_id=question, status="completed", t_ns=2))
    assert g.clarifier.awaiting_answer
    game.brain._perform(Choice("encourage"), trigger="idle")
    game.brain.action(ActionStatus(command_id=_busy(game), status="failed", t_ns=3))
    assert g.clarifier.awaiting_answer  # the question was said; only the encouragement failed


def test_a_line_sent_before_actuation_was_ever_seen_is_not_given_up_when_it_first_appears() -> None:
    # At start-up deliberation may not have heard actuation's token yet though actuation is
    # there and takes the line: only a line sent after actuation was seen going is orphaned.
    game = _talking()
    line = _busy(game)
    game.brain.actuation_changed(True)
    assert _busy(game) == line and game.host.counters["actions_lost"] == 0
