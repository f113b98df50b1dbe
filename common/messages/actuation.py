"""Actuation: what the robot actually did, and when."""

from __future__ import annotations

from typing import Annotated, Literal

from pydantic import Field

from common.messages.base import Message, register
from common.messages.fields import (
    MAX_MAP_ITEMS,
    CellIndex,
    Count,
    DurationS,
    Key,
    Name,
    Path,
    PlainMap,
    Real,
    Slots,
    Spoken,
    Text,
    TimeNs,
)

ActionStatusName = Literal["started", "completed", "interrupted", "failed", "rejected"]


@register
class ActionStatus(Message):
    """The life of one behaviour command: started, then completed/interrupted/failed (reliable).

    ``rejected`` replaces the whole life of a command that failed validation. ``duration_s`` is
    in world seconds: on ``started`` how long the behaviour will take (the synthesised audio's
    length, or the gesture if longer), on an end how long it took.

    v1: initial; ``audio_s``, ``audio_start_ns``, ``audio_file``, ``sent`` and ``clipped`` added
    (optional). v2: every field bounded (names 64 characters, the utterance 600, ``error``
    2,000, ``audio_file`` 4,096; durations at most a day; ``cell`` 0-15; ``sent`` plain values
    bounded all the way down; ``clipped`` pairs of finite values).
    """

    KIND = "actuation.action"
    VERSION = 2

    command_id: Name
    status: ActionStatusName
    behaviour: Name = ""
    utterance: Spoken = ""
    emotion: Name = "neutral"
    gesture: Name = "none"
    cell: CellIndex | None = None
    face: Name | None = None
    params: Slots = Field(default_factory=dict)
    t_ns: TimeNs
    duration_s: DurationS | None = None
    error: Text | None = None
    audio_s: DurationS | None = None
    """Length of the synthesised speech in seconds of audio (world seconds), if any."""
    audio_start_ns: TimeNs | None = None
    """Wall time the first audio sample was produced (handed to the sound device or file)."""
    audio_file: Path | None = None
    """The WAV file the speech was written to, when written to a file."""
    sent: PlainMap = Field(default_factory=dict)
    """What was actually sent to the voice and the robot, after limits were applied."""
    clipped: dict[Key, Annotated[list[Real], Field(max_length=2)]] = Field(
        default_factory=dict, max_length=MAX_MAP_ITEMS)
    """Each value a limit changed: ``name -> [requested, sent]``."""


MAX_FACE_PNG_BYTES = 512 * 1024


@register
class FaceFrame(Message):
    """One frame of the virtual robot face as a PNG image (a stream: may drop, latest wins).

    v1: initial. v2: ``t_ns`` never negative, ``frame`` at most 2**63 - 1, names at most 64
    characters.
    """

    KIND = "actuation.face_frame"
    VERSION = 2

    t_ns: TimeNs
    frame: Count
    command_id: Name | None = None
    emotion: Literal["happy", "neutral", "sad"] = "neutral"
    gesture: Name = "none"
    speaking: bool = False
    mouth: float = Field(default=0.0, ge=0.0, le=1.0)
    width: int = Field(gt=0, le=4096)
    height: int = Field(gt=0, le=4096)
    png: bytes = Field(min_length=8, max_length=MAX_FACE_PNG_BYTES)
