"""Speech: what the Speech Recognition and Analysis module heard."""

from __future__ import annotations

from pydantic import Field, model_validator

from common.messages.base import Message, register
from common.messages.fields import Name, Reason, Slots, TimeNs, Unit, Word

MAX_WORDS = 100
"""Most words in one hypothesis."""
MAX_HYPOTHESES = 20
"""Most hypotheses in one N-best list."""


class Hypothesis(Message):
    """One recognition hypothesis: words with per-word confidence, their average, intent and slots."""

    words: list[Word] = Field(max_length=MAX_WORDS)
    word_confidences: list[Unit] = Field(max_length=MAX_WORDS)
    confidence: Unit
    intent: Name | None = None
    slots: Slots = Field(default_factory=dict)

    @model_validator(mode="after")
    def _one_confidence_per_word(self) -> Hypothesis:
        if len(self.words) != len(self.word_confidences):
            raise ValueError("words and word_confidences differ in length")
        return self


@register
class Utterance(Message):
    """A recognised (or rejected) utterance with its N-best list, best first (reliable).

    v1: initial. v2: every field bounded (at most 100 words per hypothesis, word confidences
    in [0, 1], ids 64 characters, times never negative).
    """

    KIND = "speech.utterance"
    VERSION = 2

    utterance_id: Name
    start_ns: TimeNs
    end_ns: TimeNs
    rejected: bool = False
    reject_reason: Reason | None = None
    hypotheses: list[Hypothesis] = Field(default_factory=list, max_length=MAX_HYPOTHESES)
