"""The robot's emotional state: a finite-state machine over happy, neutral and sad (paper §4.4).

Rules, in priority order:

1. Whenever the person is stressed, the robot is happy, whatever it does.
2. A match while the person is excited makes the robot happy (it celebrates).
3. Repeating an instruction after a long wait makes the robot sad (empathy to re-engage).
4. Otherwise the robot is neutral.
"""

from __future__ import annotations

from dataclasses import dataclass
from typing import Literal

Emotion = Literal["happy", "neutral", "sad"]


def emotion_for(user_state: str, *, after_match: bool = False, repeated_after_wait: bool = False) -> Emotion:
    """The emotion the rules above give a coming behaviour (whatever the current emotion)."""
    if user_state == "stressed":
        return "happy"
    if after_match and user_state == "excited":
        return "happy"
    if repeated_after_wait:
        return "sad"
    return "neutral"


@dataclass
class RobotEmotion:
    """The current emotion and the transition function that moves it."""

    state: Emotion = "neutral"
    transitions: int = 0

    def next(self, user_state: str, behaviour: str, *, after_match: bool = False, repeated_after_wait: bool = False) -> Emotion:
        """Move to the emotion for the coming behaviour and return it."""
        new = emotion_for(user_state, after_match=after_match, repeated_after_wait=repeated_after_wait)
        if new != self.state:
            self.transitions += 1
        self.state = new
        return new
