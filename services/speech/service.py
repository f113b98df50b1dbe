"""The speech service: runs the recogniser and publishes each utterance's N-best result."""

from __future__ import annotations

import logging
import random

from common import topics
from common.clock import WorldClock
from common.messages.speech import Utterance
from common.service import Service
from services.speech.config import SpeechConfig
from services.speech.recognizers import RECOGNIZERS

log = logging.getLogger(__name__)


class SpeechService(Service):
    """Publishes what the recogniser heard; knows nothing of the game's decisions."""

    name = "speech"
    config_class = SpeechConfig
    outputs = (topics.SPEECH_UTTERANCES,)

    config: SpeechConfig

    def configure(self) -> None:
        """Build the recogniser named in config (and its audio source, for ``pocketsphinx``)."""
        self.settings = self.config.speech
        self.clock = WorldClock(self.config.common.time_scale)
        rng = random.Random(self.config.common.seed * 7919 + 2)
        cls = RECOGNIZERS.load(self.settings.recognizer)
        self.recognizer = cls(self, self.settings, rng, self.clock, self._publish)
        self.source_ignored = self.settings.recognizer == "sim" and self.settings.source != "sim"
        if self.source_ignored:
            log.warning("speech.source %r is ignored: the sim recognizer hears no audio (the source "
                        "applies to speech.recognizer pocketsphinx)", self.settings.source)

    def backends(self) -> dict[str, str]:
        """The recogniser in use (and its audio source)."""
        out = {"recognizer": self.settings.recognizer}
        if self.settings.recognizer != "sim":
            out["source"] = self.settings.source
        return out

    def on_start(self) -> None:
        """Start the recogniser's worker and its source."""
        start = getattr(self.recognizer, "start", None)
        if start is not None:
            start()

    def on_stop(self) -> None:
        """Release the recogniser."""
        self.recognizer.close()

    def status_notes(self) -> list[str]:
        """The recogniser's remarks (latency, source state)."""
        notes = getattr(self.recognizer, "notes", None)
        out = notes() if notes is not None else []
        if self.source_ignored:
            out.insert(0, f"speech.source {self.settings.source!r} ignored: it applies only to the "
                          f"pocketsphinx recognizer (speech.recognizer is sim)")
        return out

    def _publish(self, utt: Utterance) -> None:
        self.counters["utterances"] += 1
        if utt.rejected:
            self.counters["rejected_utterances"] += 1
        self.publish(topics.SPEECH_UTTERANCES, utt)
