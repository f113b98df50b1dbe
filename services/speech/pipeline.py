"""The recognition pipeline as configured: language, decoder, calibration, streaming, scoring.

Shared by the service's ``pocketsphinx`` recogniser, the ``brian speech`` CLI and the benchmark,
so all three run the same code on audio.
"""

from __future__ import annotations

from collections.abc import Sequence
from dataclasses import dataclass
from typing import Any

import numpy as np

from common.config import ConfigError
from common.messages.speech import Hypothesis
from services.speech.audio import RATE, Audio
from services.speech.confidence import CALIBRATION_FILE, Calibration, CalibrationError, Scoring, score
from services.speech.config import SpeechSettings
from services.speech.decoder import DecoderOptionError, GrammarDecoder
from services.speech.language import Language
from services.speech.streaming import EndpointSettings, Segment, StreamingRecognizer


@dataclass(frozen=True)
class Recognised:
    """A segment with its scoring."""

    segment: Segment
    scoring: Scoring

    def hypotheses(self) -> list[Hypothesis]:
        """The scoring as message hypotheses, best first."""
        return [
            Hypothesis(words=list(h.words), word_confidences=[round(c, 4) for c in h.word_confidences],
                       confidence=round(h.confidence, 4), intent=h.meaning.intent, slots=dict(h.meaning.slots))
            for h in self.scoring.hypotheses
        ]

    def to_json(self) -> dict[str, Any]:
        """A JSON-ready view (the CLI's output per utterance)."""
        seg, sc = self.segment, self.scoring
        return {
            "start_s": round(seg.start_s, 3),
            "end_s": round(seg.end_s, 3),
            "endpoint": seg.rule,
            "rejected": sc.rejected,
            "reject_reason": sc.reason,
            "heard": " ".join(seg.raw.words),
            "hypotheses": [
                {"words": list(h.words), "word_confidences": [round(c, 4) for c in h.word_confidences],
                 "confidence": round(h.confidence, 4),
                 "confidences": {k: round(v, 4) for k, v in h.confidences.items()},
                 "mean_word_confidence": round(float(np.mean(h.word_confidences)), 4),
                 "intent": h.meaning.intent, "slots": dict(h.meaning.slots)}
                for h in sc.hypotheses
            ],
        }


class Pipeline:
    """Everything between 16 kHz samples and scored hypotheses, built from :class:`SpeechSettings`."""

    def __init__(self, settings: SpeechSettings, deck: Sequence[str] | None = None,
                 calibration: Calibration | None = None) -> None:
        """Build the decoder (about 0.2 s).

        Args:
            settings: The speech settings.
            deck: Card names, overriding ``settings.deck``.
            calibration: The confidence model (default: read ``settings.calibration``).

        Raises:
            services.speech.decoder.DecoderError: A deck word has no pronunciation.
            services.speech.patterns.PatternError: The language file is wrong.
            common.config.ConfigError: A bad ``speech.decoder`` option, or a calibration file
                that is missing (when ``speech.calibration`` names one) or malformed; the
                message names the setting and the file.
        """
        self.settings = settings
        self.language = Language.load(deck or settings.deck)
        self.decoder = self._decoder(self.language)
        self.calibration = calibration or self._calibration(settings)
        e = settings.endpointing
        self.endpointing = EndpointSettings(e.vad_mode, e.start_window_s, e.start_ratio, e.end_window_s, e.end_ratio,
                                            e.early_end_s, e.max_speech_s)

    @staticmethod
    def _calibration(settings: SpeechSettings) -> Calibration:
        if settings.calibration is not None:
            try:
                return Calibration.load(settings.calibration, missing_ok=False)
            except CalibrationError as exc:
                raise ConfigError(f"speech.calibration: {exc}") from None
        try:
            return Calibration.load(CALIBRATION_FILE)
        except CalibrationError as exc:
            raise ConfigError(f"the shipped calibration: {exc}; refit it with brian speech calibrate") from None

    def _decoder(self, language: Language) -> GrammarDecoder:
        # bestpath off: the forward Viterbi path always ends in the grammar; the lattice's best
        # path (the N-best's first) may be partial, which the N-best mass feature sees
        options = {**self.settings.decoder, "bestpath": False}
        try:
            return GrammarDecoder(language, pronunciations=self.settings.pronunciations, **options)
        except DecoderOptionError as exc:
            raise ConfigError(str(exc)) from None

    def set_deck(self, deck: Sequence[str]) -> bool:
        """Switch the grammar to another deck's card names; True if it changed."""
        if tuple(deck) == self.language.deck:
            return False
        language = Language.load(deck)
        self.decoder = self._decoder(language)
        self.language = language
        return True

    def stream(self, seed: int = 0, fresh_channel: bool = True) -> StreamingRecognizer:
        """A streaming recogniser for one audio stream.

        Args:
            seed: Seed of the noise floor.
            fresh_channel: Forget what the decoder learnt of the channel (its cepstral mean);
                False continues the previous stream's channel.
        """
        return StreamingRecognizer(self.decoder, self.endpointing, self.settings.floor_dbfs, seed, fresh_channel)

    def score(self, segment: Segment) -> Recognised:
        """Score one segment (a truncated one is rejected)."""
        if segment.truncated:
            return Recognised(segment, Scoring((), True, f"speech longer than {self.endpointing.max_speech_s:g} s"))
        s = self.settings
        return Recognised(segment, score(segment.raw, self.language, self.calibration, s.confidence,
                                         s.reject_below, s.n_best))

    def recognise(self, audio: Audio | np.ndarray, block_s: float = 0.1, seed: int = 0,
                  fresh_channel: bool = True) -> list[Recognised]:
        """Stream a whole recording through the recogniser; every segment found, scored.

        Args:
            audio: The recording (float or int16 samples at 16 kHz, or :class:`Audio`).
            block_s: Block size fed at a time.
            seed: Seed of the noise floor.
            fresh_channel: Start from the decoder's initial channel state (so the result does
                not depend on earlier recordings); False continues the previous channel.
        """
        x = audio.samples if isinstance(audio, Audio) else np.asarray(audio)
        sr = self.stream(seed, fresh_channel)
        block = max(1, int(block_s * RATE))
        segments: list[Segment] = []
        for i in range(0, len(x), block):
            segments += sr.feed(x[i:i + block])
        segments += sr.end()
        return [self.score(seg) for seg in segments]
