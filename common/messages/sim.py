"""The simulated world: ground truth that drives the sensor services' simulated backends.

Only the ``sim`` process publishes these; in a real deployment nothing does.
"""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from common.messages.base import Message, register
from common.messages.fields import CellIndex, Name, PlainMap, RawBpm, Slots, Spoken, TimeNs, Unit


@register
class WorldBoard(Message):
    """The true board: the deal (face ids) and each cell's state (sensor stream).

    v1: initial. v2: ``faces`` are indexes into ``face_names`` (0-7), names at most 64
    characters, ``occluded`` at most 16 cell indexes, ``t_ns`` never negative.
    """

    KIND = "sim.board"
    VERSION = 2

    t_ns: TimeNs
    faces: list[Annotated[int, Field(ge=0, le=7)]] = Field(min_length=16, max_length=16)
    face_names: list[Name] = Field(min_length=8, max_length=8)
    states: list[Literal["face_down", "face_up", "removed"]] = Field(min_length=16, max_length=16)
    occluded: list[CellIndex] = Field(default_factory=list, max_length=16)


@register
class PersonAct(Message):
    """Something the simulated person did: a move on the board or an utterance (reliable).

    v1: initial. v2: ``move`` plain values with every string, list and map bounded, names at
    most 64 characters, ``text`` 600, ``t_ns`` never negative.
    """

    KIND = "sim.person_act"
    VERSION = 2

    t_ns: TimeNs
    act: Literal["move", "say"]
    move: PlainMap | None = None
    intent: Name | None = None
    slots: Slots = Field(default_factory=dict)
    text: Spoken = ""
    speaker: Name = "person"


@register
class RawHeartRate(Message):
    """One raw sample from the simulated ear-clip sensor (None = dropout).

    ``bpm`` is raw: impossible readings (negative, 0, far too high) are the physio pipeline's to
    reject and count by reason, so only values beyond any sensor's scale (+-1000) fail here.

    v1: initial. v2: ``bpm`` finite within +-1000, ``t_ns`` never negative.
    """

    KIND = "sim.heart_rate"
    VERSION = 2

    t_ns: TimeNs
    bpm: RawBpm | None = None
    contact: bool = True


@register
class PersonTruth(Message):
    """The simulated person's hidden state, for measuring how well the robot reads it.

    v1: initial. v2: ``stress`` and ``excitement`` in [0, 1], ``t_ns`` never negative.
    """

    KIND = "sim.truth"
    VERSION = 2

    t_ns: TimeNs
    user_state: Literal["excited", "pleased", "neutral", "stressed"]
    stress: Unit
    excitement: Unit
