"""When deliberation judges the user state for a round's reaction (``outcome_settle_s``).

The brain runs on a fake host: timers are kept, not run, and fired by the test, so nothing
sleeps; delays are checked in wall seconds under the time scale (``WorldClock.wall_delay``).
"""

from __future__ import annotations

from typing import Any

import pytest

from common.clock import WorldClock
from common.game import N_CELLS
from common.messages.actuation import ActionStatus
from common.messages.physio import HeartRate, SensorState
from common.messages.speech import Utterance
from common.messages.vision import CardEvent, CellObservation
from services.deliberation.brain import RobotBrain
from services.deliberation.config import DeliberationSettings
from services.deliberation.policy import Choice, RulePolicy
from services.deliberation.user_state import HeldReaction, reaction_delay_s
from tests.harness.brain_host import Host

TIME_SCALE = 10.0


FACES = {0: "cat", 1: "dog", 2: "cat", 3: "dog"}


class Game:
    """A game on the fake host, past the greeting, and a board that emits vision's events."""

    def __init__(self, **settings: Any) -> None:
        self.host = Host(clock=WorldClock(TIME_SCALE), **settings)
        self.brain = RobotBrain(self.host, "r1")  # type: ignore[arg-type]
        self.states = ["face_down"] * N_CELLS
        self.brain.request("start", "ida")
        self.end_behaviour()  # the greeting ends: playing
        self.heart("low")

    def end_behaviour(self) -> None:
        g = self.brain.game
        assert g is not None and g.busy is not None
        self.brain.action(ActionStatus(command_id=g.busy, status="completed", t_ns=0))

    def heart(self, arousal: str, valid: bool = True) -> None:
        self.brain.heart_rate(HeartRate(t_ns=0, bpm=80.0 if valid else None, valid=valid,
                                        arousal=arousal if valid else "unknown"))  # type: ignore[arg-type]

    def _event(self, kind: str, cells: list[int]) -> None:
        board = [CellObservation(state=s, face=FACES.get(i) if s == "face_up" else None, confidence=0.9)  # type: ignore[arg-type]
                 for i, s in enumerate(self.states)]
        self.brain.card_event(CardEvent(event=kind, cells=cells, faces=[FACES.get(c) for c in cells],  # type: ignore[arg-type]
                                        confidence=0.9, board=board, frame_ns=0))

    def flip(self, cell: int) -> None:
        self.states[cell] = "face_up"
        self._event("card_flipped_up", [cell])
        up = [i for i, s in enumerate(self.states) if s == "face_up"]
        if len(up) == 2 and FACES[up[0]] == FACES[up[1]]:
            self._event("pair_matched", up)

    def back(self, *cells: int) -> None:
        for c in cells:
            self.states[c] = "face_down"
        self._event("cards_flipped_back", list(cells))

    def mismatch(self) -> None:
        self.flip(0)
        self.flip(1)

    def leave_one_pair(self) -> None:
        """Seven pairs found: the last pair is at cells 0 and 2, every other cell empty."""
        g = self.brain.game
        assert g is not None
        g.view.pairs_found = 7
        for i in range(N_CELLS):
            if i not in (0, 2):
                self.states[i] = g.view.states[i] = "empty"

    def reactions(self) -> list[Any]:
        return [d for d in self.host.decisions() if d.trigger.startswith("round_")]


def test_the_reaction_waits_for_the_settle_time_under_the_time_scale() -> None:
    game = Game()
    game.mismatch()
    assert game.reactions() == []
    (timer,) = game.host.settle_timers()
    assert timer.delay == pytest.approx(DeliberationSettings().outcome_settle_s / TIME_SCALE)
    timer.fn()
    (reaction,) = game.reactions()
    assert reaction.trigger == "round_mismatched"


def test_the_reaction_is_chosen_on_the_state_once_the_heart_has_responded() -> None:
    game = Game(outcome_settle_on_high=False)
    game.mismatch()
    game.heart("low")  # the heart has not moved yet...
    game.heart("high")  # ...then it rises with the person's stress
    assert game.reactions() == []  # with outcome_settle_on_high off it waits the whole time
    game.host.settle_timers()[0].fn()
    (reaction,) = game.reactions()
    assert reaction.user_state == "stressed"
    assert reaction.behaviour == "encourage"  # the rule policy's answer to a stressed mismatch


def test_a_high_sample_ends_the_wait_at_once() -> None:
    game = Game()
    game.mismatch()
    game.heart("low")
    assert game.reactions() == []
    game.heart("high")
    (reaction,) = game.reactions()
    assert reaction.user_state == "stressed"
    assert game.host.settle_timers() == []  # the timer is cancelled: no second reaction
    assert len(game.reactions()) == 1


def test_reacting_at_once_reads_the_state_before_the_heart_moved() -> None:
    game = Game(outcome_settle_s=0.0)
    game.mismatch()
    (reaction,) = game.reactions()
    assert reaction.user_state == "neutral"
    assert game.host.settle_timers() == []


def test_turning_the_cards_back_before_the_reaction_gets_one_reaction_knowing_the_round() -> None:
    # Not "turn both cards face down" to someone who just did, then a second reaction.
    game = Game(outcome_settle_on_high=False)
    game.mismatch()
    game.heart("high")  # stressed by the mismatch; the reaction is still held (no early end on high)
    assert game.host.settle_timers()
    game.back(0, 1)  # flipped back before the settle time
    assert game.reactions() == [] and game.host.settle_timers() == []
    last = game.host.decisions()[-1]
    assert (last.trigger, last.behaviour, last.user_state) == ("flipped_back", "encourage", "stressed")
    g = game.brain.game
    assert g is not None and g.pending is None  # nothing queued behind it

    calm = Game(outcome_settle_on_high=False)
    calm.mismatch()
    before = len(calm.host.decisions())
    calm.back(0, 1)  # not stressed: the rule's reaction to the round was the instruction, now done
    assert len(calm.host.decisions()) == before and calm.host.settle_timers() == []


def test_the_situation_tells_the_policy_which_round_the_act_followed() -> None:
    seen = []
    game = Game(outcome_settle_on_high=False)
    game.brain.host.policy.choose = lambda s: seen.append(s)  # type: ignore[method-assign]
    game.mismatch()
    game.back(0, 1)
    assert [(s.trigger, s.after_round, s.face_up) for s in seen] == [("flipped_back", "round_mismatched", 0)]
    game.flip(0)
    game.flip(2)  # a match, held
    game.states[0] = game.states[2] = "empty"
    game._event("pair_removed", [0, 2])
    assert [(s.trigger, s.after_round) for s in seen[1:]] == [("removed", "round_matched")]


def test_the_rule_policy_celebrates_a_pair_taken_before_it_reacted() -> None:
    from services.deliberation.policy import Situation

    rule = RulePolicy()
    taken = Situation("removed", 0, False, "excited", after_round="round_matched")
    assert rule.choose(taken).behaviour == "celebrate"
    assert rule.choose(Situation("removed", 0, False, "excited")) is None
    turned = Situation("flipped_back", 0, False, "stressed", after_round="round_mismatched")
    assert rule.choose(turned).behaviour == "encourage"
    assert rule.choose(Situation("flipped_back", 0, False, "neutral", after_round="round_mismatched")) is None


def test_a_question_during_the_wait_is_answered_after_the_reaction() -> None:
    game = Game(outcome_settle_on_high=False)
    game.mismatch()
    game.brain.utterance(Utterance(utterance_id="u1", start_ns=0, end_ns=1, rejected=True, reject_reason="noise"))
    (reaction,) = game.reactions()
    assert reaction.trigger == "round_mismatched"
    assert game.host.settle_timers() == []


def test_without_a_heart_rate_the_robot_reacts_at_once_on_performance() -> None:
    game = Game()
    game.brain.sensor_state(SensorState(t_ns=0, state="lost"))
    game.mismatch()
    (reaction,) = game.reactions()
    assert reaction.user_state == "neutral"
    assert game.host.settle_timers() == []

    absent = Game()
    absent.host.peers_alive["physio@r1"] = False
    absent.mismatch()
    assert len(absent.reactions()) == 1


def test_losing_the_sensor_during_the_wait_reacts_at_once() -> None:
    game = Game()
    game.mismatch()
    game.brain.sensor_state(SensorState(t_ns=0, state="lost"))
    (reaction,) = game.reactions()
    assert reaction.user_state == "neutral"
    assert game.host.settle_timers() == []


def test_a_behaviour_still_running_at_the_settle_time_queues_the_reaction() -> None:
    game = Game(outcome_settle_on_high=False)
    rule = game.host.policy.choose
    # The person waits; the robot encourages them (an instruction to flip the second card would
    # be cut short by the round: test_delib_overtaken.py).
    game.host.policy.choose = lambda s: Choice("encourage") if s.trigger == "idle" else rule(s)  # type: ignore[method-assign]
    game.flip(0)
    game.brain._on_idle()
    assert game.brain.game is not None and game.brain.game.busy is not None
    game.flip(1)
    game.heart("high")
    game.host.settle_timers()[0].fn()
    assert game.reactions() == []
    g = game.brain.game
    assert g.pending is not None and g.pending.trigger == "round_mismatched" and g.pending.user_state == "stressed"
    game.end_behaviour()
    assert game.reactions()[0].user_state == "stressed"


def test_the_last_pair_taken_before_the_settle_time_is_answered_by_the_closing_line(monkeypatch) -> None:
    game = Game(outcome_settle_on_high=False)
    game.leave_one_pair()
    game.flip(0)
    game.flip(2)
    assert game.host.settle_timers()
    game.states[0] = game.states[2] = "empty"
    game._event("pair_removed", [0, 2])
    assert game.reactions() == []
    assert game.host.decisions()[-1].trigger == "game_over"
    assert game.host.settle_timers() == []


def test_the_rule_itself() -> None:
    assert reaction_delay_s(2.0, have_heart_rate=True) == 2.0
    assert reaction_delay_s(2.0, have_heart_rate=False) == 0.0
    assert reaction_delay_s(0.0, have_heart_rate=True) == 0.0
    held = HeldReaction(on_high=True)
    assert not held.hold("round_matched", 10.0, 0.0) and not held.held
    assert held.hold("round_matched", 10.0, 2.0) and held.due_s == 12.0
    assert not held.responded("low") and held.responded("high")
    assert held.take() == "round_matched" and held.take() is None
    assert not HeldReaction(on_high=False).responded("high")


class RecordingPolicy(RulePolicy):
    """The rule policy, remembering every situation it was asked about."""

    def __init__(self) -> None:
        self.asked: list[Any] = []

    def choose(self, s):  # type: ignore[override]
        self.asked.append(s)
        return super().choose(s)


def test_the_policy_gets_the_heart_rate_rise_when_the_behaviour_starts() -> None:
    game = Game(outcome_settle_s=0.0)
    game.host.policy = policy = RecordingPolicy()
    game.brain.heart_rate(HeartRate(t_ns=0, bpm=88.0, valid=True, arousal="high", baseline_bpm=80.0,
                                    delta_bpm=8.0))
    game.mismatch()
    assert policy.asked[-1].trigger == "round_mismatched"
    assert policy.asked[-1].arousal_rise_bpm == pytest.approx(8.0)
    game.end_behaviour()
    game.brain.sensor_state(SensorState(state="lost", t_ns=0))  # no reading: no rise
    game.back(0, 1)
    game.mismatch()
    assert policy.asked[-1].arousal_rise_bpm is None
