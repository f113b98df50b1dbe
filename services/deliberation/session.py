"""One game in progress: who plays, what the robot knows, what it is doing."""

from __future__ import annotations

from dataclasses import dataclass, field

from services.deliberation.clarification import Clarifier
from services.deliberation.emotion import RobotEmotion
from services.deliberation.game_view import GameView
from services.deliberation.policy import Situation



@dataclass
class GameSession:
    """The state of one game (phase: greeting, playing, closing, ended)."""

    game_id: str
    user_id: str
    clarifier: Clarifier
    started_world_s: float
    view: GameView = field(default_factory=GameView)
    emotion: RobotEmotion = field(default_factory=RobotEmotion)
    phase: str = "greeting"
    busy: str | None = None
    busy_behaviour: str | None = None
    busy_trigger: str | None = None
    pending: Situation | None = None
    pending_reply: tuple[str, object] | None = None
    question: str | None = None  # the last "did you say ...?" command
    question_ns: int | None = None  # when it began to be said (wall ns; when decided until reported)
    idle_repeats: int = 0
    interactions: int = 0
    user_state: str = "neutral"
    helps: int = 0
    clarifications: int = 0
    end_reason: str = ""

    def queue(self, situation: Situation) -> None:
        """Keep ``situation`` for when the robot is free: the latest one, but never drop a question.

        The robot answers the game as it is when it is free to speak, not as it was while it
        spoke; a request waiting for an answer is kept even when the person moves on.
        """
        if self.pending is None or self.pending.trigger != "request" or situation.trigger == "request":
            self.pending = situation

    def stats(self, now_world_s: float) -> dict[str, int | float | str]:
        """Figures of the game for the ``ended`` event."""
        return {
            "pairs_found": self.view.pairs_found,
            "rounds": self.view.rounds,
            "mismatches": self.view.mismatches,
            "interactions": self.interactions,
            "helps": self.helps,
            "clarifications": self.clarifications,
            "duration_s": round(now_world_s - self.started_world_s, 1),
        }
