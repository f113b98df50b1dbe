"""User state fusion (paper Table 1, as reconstructed): arousal crossed with last-round performance."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from common.config import Section

State = Literal["excited", "pleased", "neutral", "stressed"]


class UserStateRule(Section):
    """The fusion table and its fallbacks (config, so the reconstruction can be replaced).

    Attributes:
        high_matched: High arousal after a match (text-supported: excited).
        high_unmatched: High arousal after no match (text-supported: stressed).
        low_matched: Low arousal after a match (inferred: pleased).
        low_unmatched: Low arousal after no match (inferred: neutral).
        before_first_round: Performance before any round has been played (counted as no match).
    """

    high_matched: State = "excited"
    high_unmatched: State = "stressed"
    low_matched: State = "pleased"
    low_unmatched: State = "neutral"
    before_first_round: Literal["matched", "unmatched"] = Field(default="unmatched")


def fuse(arousal: str, last_round_matched: bool | None, rule: UserStateRule) -> State:
    """The user state for ``arousal`` (high/low/unknown) and the last round's outcome.

    Unknown arousal (no baseline yet, or the sensor is lost) is read as low: the state then
    rests on performance alone. ``arousal`` is the configured estimator's reading
    (``deliberation.arousal``, :mod:`services.deliberation.arousal_model`: the fitted model by
    default, or physio's own, the paper's rule).
    """
    matched = last_round_matched if last_round_matched is not None else rule.before_first_round == "matched"
    high = arousal == "high"
    if high:
        return rule.high_matched if matched else rule.high_unmatched
    return rule.low_matched if matched else rule.low_unmatched


# -- when the state is judged for a round's reaction ---------------------------------------------

OUTCOME_SETTLE_S = 2.0
"""Default of ``deliberation.outcome_settle_s``: how long (world seconds) the reaction to a round
waits for the heart to respond to the outcome. Measured in ``docs/physio.md`` ("When the state
is judged"): the heart follows arousal with a 2 s time constant, so at the outcome instant the
fused state is mostly the previous round's arousal (excited right 42-49 %, stressed 35-40 %)."""


def reaction_delay_s(settle_s: float, have_heart_rate: bool) -> float:
    """World seconds to hold a round's reaction before judging the user state for it.

    ``settle_s`` while a heart rate is coming in; 0 without one (sensor lost, physio gone): the
    state then rests on performance alone, which waiting cannot improve, so the robot reacts
    at once as it always did.
    """
    return settle_s if have_heart_rate and settle_s > 0.0 else 0.0


FOLLOW_UP = {"round_mismatched": "cards_flipped_back", "round_matched": "pair_removed"}
"""A held round's outcome -> the card event that does what the round asks of the person. If
their act is that event, the act's situation is the one reaction, knowing the round
(``Situation.after_round``): the robot does not ask for what was just done."""


_ANY_ACT = frozenset({"card_up", "one_up", "round_matched", "round_mismatched", "flipped_back", "removed", "request"})

CARRIED_OUT_BY: dict[str, frozenset[str]] = {
    "instruct.remove_pair": frozenset({"removed"}),
    "instruct.flip_back": frozenset({"flipped_back"}),
    "instruct.flip_second": frozenset({"card_up", "round_matched", "round_mismatched"}),
    "instruct.flip_cards": frozenset({"card_up", "one_up", "round_matched", "round_mismatched"}),
    "instruct.reengage": _ANY_ACT,
}
"""An instruction -> the situations that mean the person has done what it asks. A behaviour
runs until actuation reports it ended *or the person acts*: when one of these arrives while its
instruction is still being performed (typically decided just before the act, so spoken just
after it), the instruction is cut short and the act answered at once, rather than the robot
finishing "please take the pair off the board" to someone who just did. ``card_up`` is a card
turned over, which is no situation of its own yet (the round, or one card up, comes later): the
instruction is then only cut short. Any other behaviour (praise, comfort, a help answer) is never
cut off mid-sentence: what the person did waits."""


class HeldReaction:
    """A round's reaction waiting for the heart to respond (at most one at a time).

    :meth:`hold` keeps the trigger with the world time it is due; whoever runs the clock (the
    brain's timer, the benchmark's event loop) calls :meth:`take` when it is due, when a
    heart-rate sample after the outcome shows the response (:meth:`responded`: it reads high,
    if ``on_high``), when the person acts before then (the reaction is then chosen at once, on the state known at that
    moment and the board as the outcome left it, before the new act is handled: no
    interaction is lost or reordered), or when the heart rate is lost. :meth:`drop` forgets
    it (the game ended).
    """

    def __init__(self, on_high: bool = True) -> None:
        """Args:
        on_high: React at the first sample after the outcome that reads high arousal, rather
            than always waiting the whole settle time (``deliberation.outcome_settle_on_high``).
        """
        self.on_high = on_high
        self.trigger: str | None = None
        self.due_s: float = 0.0
        self.since_s: float = 0.0

    @property
    def held(self) -> bool:
        """Whether a reaction is waiting."""
        return self.trigger is not None

    def hold(self, trigger: str, now_s: float, delay_s: float) -> bool:
        """Hold ``trigger`` until ``now_s + delay_s``; False (nothing held) when ``delay_s`` is 0."""
        if delay_s <= 0.0:
            return False
        self.trigger, self.since_s, self.due_s = trigger, now_s, now_s + delay_s
        return True

    def responded(self, arousal: str) -> bool:
        """Whether a sample taken after the outcome, with this ``arousal``, ends the wait."""
        return self.held and self.on_high and arousal == "high"

    def take(self) -> str | None:
        """The held trigger, now to be reacted to (None if nothing was held)."""
        trigger, self.trigger = self.trigger, None
        return trigger

    def drop(self) -> None:
        """Forget the held reaction."""
        self.trigger = None
