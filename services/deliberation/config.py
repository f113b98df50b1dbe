"""Deliberation service configuration."""

from __future__ import annotations

from pydantic import Field

from pathlib import Path

from common.config import Section, ServiceConfig
from services.deliberation.arousal_model import ArousalSettings
from services.deliberation.clarification import ClarificationSettings
from services.deliberation.learned import LearnedPolicySettings
from services.deliberation.user_state import OUTCOME_SETTLE_S, UserStateRule


class DeliberationSettings(Section):
    """How the robot decides.

    Attributes:
        policy: Behaviour policy backend: ``rule`` (the hand-written baseline) or ``maxq`` (the
            learned policy, personalised on-line).
        robots: Robots served at once, each with its own game (default: ``common.robot``).
        store_file: The per-person learned state (default: ``<data_dir>/deliberation/users.sqlite3``).
        second_card_wait_s: World seconds to wait for the second card of a round before
            reacting to the first alone.
        idle_timeout_s: World seconds without any action by the person before the robot
            re-engages them.
        action_watchdog_s: World seconds after which a behaviour that actuation never reported
            finished is given up on (actuation may have died).
        outcome_settle_s: World seconds the reaction to a round waits, while a heart rate is
            coming in, so that the user state it is chosen on includes the heart's response
            to the outcome (it follows arousal with a time constant of about 2 s). The
            reaction is chosen at once if the person acts first, and without waiting when
            there is no heart rate (performance alone does not change by waiting); 0 reacts
            at once always (:func:`services.deliberation.user_state.reaction_delay_s`).
        outcome_settle_on_high: End that wait at the first heart-rate sample after the outcome
            that reads high arousal (the heart has responded); False waits the whole
            ``outcome_settle_s`` whatever the samples say.
        user_state: The user-state fusion table.
        arousal: Which arousal estimator feeds that table: ``fitted`` (default; heart rate and
            game context, :mod:`services.deliberation.arousal_model`) or ``rule`` (physio's
            reading, the paper's rule).
        clarification: Clarification dialogue thresholds.
        learned: The learned policy's settings.
    """

    policy: str = "rule"
    robots: list[str] = Field(default_factory=list)
    store_file: Path | None = None
    second_card_wait_s: float = Field(default=5.0, gt=0.0)
    idle_timeout_s: float = Field(default=25.0, gt=0.0)
    action_watchdog_s: float = Field(default=30.0, gt=0.0)
    outcome_settle_s: float = Field(default=OUTCOME_SETTLE_S, ge=0.0, le=10.0)
    outcome_settle_on_high: bool = True
    user_state: UserStateRule = Field(default_factory=UserStateRule)
    arousal: ArousalSettings = Field(default_factory=ArousalSettings)
    clarification: ClarificationSettings = Field(default_factory=ClarificationSettings)
    learned: LearnedPolicySettings = Field(default_factory=LearnedPolicySettings)


class DeliberationConfig(ServiceConfig):
    """Config of the deliberation service."""

    deliberation: DeliberationSettings = Field(default_factory=DeliberationSettings)
