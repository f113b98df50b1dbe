"""Behaviour policies: what the robot does in a situation. The rule policy is the baseline."""

from __future__ import annotations

from dataclasses import dataclass, field
from typing import Protocol

from services.deliberation.clarification import Request

HELP_BEHAVIOUR = {"recall": "help.recall", "identify": "help.identify", "localise": "help.localise", "help": "help.hint"}


@dataclass(frozen=True)
class Situation:
    """What deliberation knows when it must act.

    Attributes:
        trigger: ``start``, ``round_matched``, ``round_mismatched``, ``one_up``, ``flipped_back``,
            ``removed``, ``request``, ``idle``.
        face_up: Cards face up (0, 1 or 2).
        face_up_match: Two cards up that match.
        user_state: excited / pleased / neutral / stressed.
        request: The confirmed request, for the ``request`` trigger.
        idle_repeats: Idle time-outs in a row without the person acting.
        pairs_found: Pairs removed so far.
        human_act: What the person just did, in the learning task's terms (``flip``, ``ask_help``...).
        answer_known: Whether the robot knows the answer to the person's question.
        robot: The robot whose game this is.
        arousal_rise_bpm: The person's heart rate above their baseline when the situation is
            decided (physio's ``delta_bpm``), or None without a valid reading and a baseline.
            Only the learned policy's graded relief signal reads it.
        after_round: For ``flipped_back`` and ``removed``: the round (``round_matched`` or
            ``round_mismatched``) the person followed up before the robot had reacted to it, so
            that this one reaction answers both; else None.
        world_s: World time when it is decided (the game clock, seconds): the learned policy
            discounts the interaction it ends by the time it took, as stage 1 learned; None:
            not known (then an interaction counts as :data:`UNTIMED_INTERACTION_S`).
    """

    trigger: str
    face_up: int
    face_up_match: bool
    user_state: str
    request: Request | None = None
    idle_repeats: int = 0
    pairs_found: int = 0
    human_act: str = "none"
    answer_known: bool = False
    robot: str = ""
    arousal_rise_bpm: float | None = None
    after_round: str | None = None
    world_s: float | None = None


UNTIMED_INTERACTION_S = 7.5
"""What an interaction counts as, in seconds, when its situations carry no time: the simulated
task's mean (7.48 s over 100 games of a random robot: a robot line, the person's think time and
move)."""


@dataclass(frozen=True)
class Choice:
    """A policy's answer: the behaviour, whether it explored, and the values behind it.

    Attributes:
        behaviour: The vocabulary behaviour to perform.
        explored: Chosen by exploration rather than greedily.
        values: The values the choice was made on.
        variant: The vocabulary variant (None: the one the robot's knowledge allows).
        primitive: The learned policy's primitive action, if any.
        reward: The reward the previous behaviour earned (on-line learning), if any.
        updates: Learned values changed by this step, to be committed before acting.
    """

    behaviour: str
    explored: bool = False
    values: dict[str, float] = field(default_factory=dict)
    variant: str | None = None
    primitive: str | None = None
    reward: float | None = None
    updates: tuple = ()


class Policy(Protocol):
    """Anything that maps a situation to a behaviour (or to silence: None)."""

    name: str

    def choose(self, situation: Situation) -> Choice | None:
        """The behaviour for ``situation``, or None to stay quiet."""


class RulePolicy:
    """Hand-written rules: the baseline every learned policy is measured against.

    - A request gets the matching help (recall, identify, localise, or a hint); a wish to stop
      ("I am done") gets encouragement (one misheard word must not end a game), a break a pause.
    - A match is celebrated.
    - A mismatch gets encouragement when the person is stressed, else the flip-back instruction.
    - After an idle time-out the robot gives the instruction the board calls for; a repeated
      time-out with nothing up becomes a re-engagement line.
    """

    name = "rule"

    def choose(self, s: Situation) -> Choice | None:
        """See the class docstring."""
        if s.trigger == "request" and s.request is not None:
            if s.request.intent in HELP_BEHAVIOUR:
                return Choice(HELP_BEHAVIOUR[s.request.intent])
            if s.request.intent == "break":
                return Choice("pause")
            if s.request.intent == "done":
                return Choice("encourage")
            return None
        if s.after_round == "round_matched":  # the pair is already off the board: still celebrate
            return Choice("celebrate")
        if s.after_round == "round_mismatched":  # already turned back: no instruction to do it
            return Choice("encourage") if s.user_state == "stressed" else None
        if s.trigger == "round_matched":
            return Choice("celebrate")
        if s.trigger == "round_mismatched":
            return Choice("encourage" if s.user_state == "stressed" else "instruct.flip_back")
        if s.trigger == "idle":
            if s.face_up == 2:
                return Choice("instruct.remove_pair" if s.face_up_match else "instruct.flip_back")
            if s.face_up == 1:
                return Choice("instruct.flip_second")
            return Choice("instruct.reengage" if s.idle_repeats > 0 else "instruct.flip_cards")
        return None
