"""Simulated world configuration."""

from __future__ import annotations

from pydantic import Field

from common.config import Section, ServiceConfig
from common.game import DEFAULT_FACE_NAMES


class SimSettings(Section):
    """The simulated person and their sensors.

    Attributes:
        profile: Person profile name (``common/sim/profiles/<name>.yaml``) or a file path.
        face_names: The deck's card names, by face id.
        hr_rate_hz: Raw sensor readings per world second.
        hand_s: World seconds a hand hides the cell it moves.
        truth_period_s: World seconds between hidden-state reports (also sent on change).
        board_period_s: World seconds between repeats of the true board, which is otherwise sent
            only when it changes (None: no repeats). A camera sees the table all the time; when
            the world's board crosses a link that can fail (the two-host fault test cuts it), a
            board lost in transit is then seen at the next repeat rather than never.
    """

    profile: str = "default"
    face_names: list[str] = Field(default_factory=lambda: list(DEFAULT_FACE_NAMES), min_length=8, max_length=8)
    hr_rate_hz: float = Field(default=2.0, gt=0.0, le=50.0)
    hand_s: float = Field(default=0.6, ge=0.0, le=5.0)
    truth_period_s: float = Field(default=1.0, gt=0.0)
    board_period_s: float | None = Field(default=None, gt=0.0)


class SimConfig(ServiceConfig):
    """Config of the simulated world."""

    sim: SimSettings = Field(default_factory=SimSettings)
