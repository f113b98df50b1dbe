"""Vision: what the Activity State module sees on the board."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from common.messages.base import Message, register
from common.messages.fields import CellIndex, Name, TimeNs, Unit

CellView = Literal["face_down", "face_up", "empty", "occluded"]
CardEventKind = Literal["card_flipped_up", "cards_flipped_back", "pair_matched", "pair_removed"]


class CellObservation(Message):
    """What vision sees in one of the 16 cells (cell index = row * 4 + column)."""

    state: CellView
    face: Name | None = None
    confidence: Unit


@register
class BoardState(Message):
    """A board snapshot (sensor stream: latest wins).

    v1: initial. v2: ``frame_ns`` never negative, face names at most 64 characters.
    """

    KIND = "vision.board"
    VERSION = 2

    frame_ns: TimeNs
    cells: list[CellObservation] = Field(min_length=16, max_length=16)
    confidence: Unit


@register
class CardEvent(Message):
    """A stable change on the board, published once (reliable).

    v1: initial. v2: ``cells`` are cell indexes 0-15, at most 2 ``faces`` of at most 64
    characters, ``frame_ns`` never negative.
    """

    KIND = "vision.card_event"
    VERSION = 2

    event: CardEventKind
    cells: list[CellIndex] = Field(min_length=1, max_length=2)
    faces: list[Name | None] = Field(default_factory=list, max_length=2)
    confidence: Unit
    board: list[CellObservation] = Field(min_length=16, max_length=16)
    frame_ns: TimeNs
