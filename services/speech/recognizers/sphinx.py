"""The ``pocketsphinx`` recogniser: grammar speech recognition on audio from a named source.

One worker thread owns the decoder: it takes audio chunks from the source (any thread), runs
them through the streaming recogniser and scores each segment. Results go back to the service
loop, which publishes each one when a real-time recogniser would have had it: at the wall time
of the endpoint in its stream's clock (world time for the simulated person) plus the time the
decoder took to finish. A result the worker is late with (the CPU fell behind a high time scale)
is published at once and counted in status.

When the source can hear the robot (``speech.own_voice``), an utterance that fell mostly while
the robot was speaking is dropped and counted (``own_voice_ignored``): see ``own_voice.py``.
"""

from __future__ import annotations

import logging
import queue
import random
import statistics
import threading
import time
import uuid
from collections import deque
from collections.abc import Callable
from dataclasses import dataclass

import numpy as np

from common.clock import WorldClock
from common.config import ConfigError
from common import topics
from common.messages.actuation import ActionStatus
from common.messages.base import Envelope
from common.messages.speech import Utterance
from services.speech.audio import AudioError
from services.speech.config import SpeechSettings
from services.speech.decoder import DecoderError
from services.speech.own_voice import OwnVoice
from services.speech.patterns import PatternError
from services.speech.pipeline import Pipeline, Recognised
from services.speech.sources import SOURCES
from services.speech.sources.base import Chunk, Stream
from services.speech.streaming import StreamingRecognizer
from services.speech.tts import SynthesisError

log = logging.getLogger(__name__)
_LOG_FIRST_N = 20


@dataclass(frozen=True)
class _SetDeck:
    names: tuple[str, ...]


class SphinxRecognizer:
    """Streams a source's audio through pocketsphinx and publishes each utterance's N-best."""

    name = "pocketsphinx"

    def __init__(self, service: object, settings: SpeechSettings, rng: random.Random, clock: WorldClock,
                 emit: Callable[[Utterance], None]) -> None:
        """Build the pipeline and the source (no device is opened, no thread started).

        Args:
            service: The speech service (handlers, timers and counters go through it).
            settings: Speech settings.
            rng: Seeded random source (the source's voices and noise).
            clock: World clock.
            emit: Publishes a result (loop thread).

        Raises:
            ConfigError: An unknown source, a card name without pronunciation, a bad language
                file or a missing dependency.
        """
        self._svc = service
        self.settings = settings
        self.clock = clock
        self._emit = emit
        try:
            self.pipeline = Pipeline(settings)
        except ConfigError:
            raise
        except (DecoderError, PatternError, ValueError) as exc:
            raise ConfigError(f"speech: {exc}") from None
        self._queue: queue.SimpleQueue[Chunk | _SetDeck | None] = queue.SimpleQueue()
        self._thread: threading.Thread | None = None
        self._stream: Stream | None = None
        self._sr: StreamingRecognizer | None = None
        self._channel: str | None = None
        self._latency_world_s: deque[float] = deque(maxlen=500)
        self._late_world_s: deque[float] = deque(maxlen=500)
        self._logged: dict[str, int] = {}
        self.deck_problem: str | None = None
        self.source = SOURCES.load(settings.source)(self, settings, seed=rng.getrandbits(32))
        ov = settings.own_voice
        on = ov.ignore == "always" or (ov.ignore == "auto" and self.source.hears_robot)
        self.own_voice = OwnVoice(clock.time_scale, ov.tail_s, room=self.source.real_time) if on else None
        if self.own_voice is not None:
            service.add_handler(topics.ACTUATION_ACTIONS, self._on_robot_action)  # type: ignore[attr-defined]

    # -- the host of the source ------------------------------------------------------------------
    def submit(self, chunk: Chunk) -> None:
        """Queue audio for the worker (any thread)."""
        self._queue.put(chunk)

    def call_soon_threadsafe(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` on the service loop."""
        self._svc.call_soon_threadsafe(fn)  # type: ignore[attr-defined]

    def add_handler(self, topic: object, fn: Callable) -> None:
        """Subscribe to a bus topic."""
        self._svc.add_handler(topic, fn)  # type: ignore[attr-defined]

    def source_error(self, code: str, detail: str) -> None:
        """Count and log unusable audio (loop thread)."""
        self._count(f"audio_errors.{code}")
        n = self._logged[code] = self._logged.get(code, 0) + 1
        if n <= _LOG_FIRST_N or n % 1000 == 0:
            log.warning("speech: unusable audio (%s): %s (%d so far)", code, detail, n)

    def set_deck(self, names: list[str]) -> None:
        """Switch the grammar's card names (applied in order with the audio)."""
        self._queue.put(_SetDeck(tuple(names)))

    # -- lifecycle -------------------------------------------------------------------------------
    def start(self) -> None:
        """Start the worker, then the source."""
        self._thread = threading.Thread(target=self._run, name="speech-recogniser", daemon=True)
        self._thread.start()
        self.source.start()

    def close(self) -> None:
        """Stop the source, let the worker finish what is queued, and stop it."""
        self.source.close()
        self._queue.put(None)
        if self._thread is not None:
            self._thread.join(timeout=5.0)

    def notes(self) -> list[str]:
        """Latency and lateness of results, and the source's remarks."""
        out = list(self.source.notes())
        if self._latency_world_s:
            lat = sorted(self._latency_world_s)
            out.append(f"pocketsphinx: result p50 {statistics.median(lat) * 1000:.0f} ms (world) after the end "
                       f"of speech over the last {len(lat)}")
        if self._late_world_s:
            out.append(f"pocketsphinx: {len(self._late_world_s)} results late (the CPU fell behind the time "
                       f"scale), median {statistics.median(self._late_world_s):.2f} world s")
        if self.deck_problem:
            out.append(f"pocketsphinx: {self.deck_problem}")
        uncalibrated = self.pipeline.calibration.meta.get("note")
        if uncalibrated:  # the shipped calibration file is missing: confidences are not calibrated
            out.append(f"pocketsphinx: confidence {uncalibrated}")
        return out

    def _deck_refused(self, note: str) -> None:
        """Loop thread: a deck switch the grammar refused."""
        self._count("deck_refused")
        if note != self.deck_problem:
            log.error("speech: %s", note)
        self.deck_problem = note

    # -- the worker ------------------------------------------------------------------------------
    def _run(self) -> None:
        while True:
            item = self._queue.get()
            if item is None:
                return
            try:
                self._handle(item)
            except Exception:  # noqa: BLE001 - one bad chunk must not stop recognition
                log.exception("speech: recognition failed")
                self.call_soon_threadsafe(lambda: self._count("recogniser_errors"))
                self._stream, self._sr, self._channel = None, None, None

    def _handle(self, item: Chunk | _SetDeck) -> None:
        if isinstance(item, _SetDeck):
            try:
                changed = self.pipeline.set_deck(item.names)
            except (DecoderError, ConfigError, ValueError) as exc:
                # The grammar stays on the deck it has; status says which deck was refused and why.
                note = f"deck {list(item.names)} refused, still listening for the previous one: {exc}"
                self.call_soon_threadsafe(lambda: self._deck_refused(note))
                return
            self.deck_problem = None
            if changed:
                self._stream, self._sr, self._channel = None, None, None
            return
        if self._stream is None or item.stream.id != self._stream.id:
            if self._sr is not None and self._stream is not None:
                self._results(self._stream, self._sr.end())
            same = bool(item.stream.channel) and item.stream.channel == self._channel
            self._stream = item.stream
            self._sr = self.pipeline.stream(seed=item.stream.id, fresh_channel=not same)
            self._channel = item.stream.channel
        samples = item.samples
        if callable(samples):
            try:
                samples = samples()
            except (AudioError, SynthesisError) as exc:
                code, detail = (exc.code if isinstance(exc, AudioError) else "synthesis"), str(exc)
                self.call_soon_threadsafe(lambda: self.source_error(code, detail))
                samples = None
        if samples is not None:
            samples = np.asarray(samples, dtype=np.float32).reshape(-1)
            if not np.all(np.isfinite(samples)):
                self.call_soon_threadsafe(lambda: self.source_error("not_audio", "samples are not finite numbers"))
                samples = None
        assert self._sr is not None
        segments = self._sr.feed(samples) if samples is not None else []
        if item.end:
            segments += self._sr.end()
            self._stream, self._sr = None, None
        self._results(item.stream, segments)

    def _results(self, stream: Stream, segments: list) -> None:
        for seg in segments:
            rec = self.pipeline.score(seg)
            sc = rec.scoring
            utt = Utterance(utterance_id=uuid.uuid4().hex[:12], start_ns=stream.wall_ns(seg.start_s),
                            end_ns=stream.wall_ns(seg.end_s), rejected=sc.rejected, reject_reason=sc.reason,
                            hypotheses=rec.hypotheses())
            due_ns = stream.wall_ns(seg.endpoint_s) + int(seg.finish_s * 1e9)
            self.call_soon_threadsafe(lambda u=utt, d=due_ns, s=stream, r=rec: self._deliver(u, d, s, r))

    # -- back on the loop ------------------------------------------------------------------------
    def _deliver(self, utt: Utterance, due_ns: int, stream: Stream, rec: Recognised) -> None:
        delay = (due_ns - time.time_ns()) / 1e9
        if delay > 0:
            self._svc.call_later(delay, lambda: self._publish(utt, stream, rec))  # type: ignore[attr-defined]
            return
        if -delay * stream.scale > 0.05:
            self._late_world_s.append(-delay * stream.scale)
            self._count("late_results")
        self._publish(utt, stream, rec)

    def _on_robot_action(self, msg: ActionStatus, env: Envelope) -> None:
        assert self.own_voice is not None
        self.own_voice.on_action(msg)

    def _publish(self, utt: Utterance, stream: Stream, rec: Recognised) -> None:
        self._latency_world_s.append((time.time_ns() - utt.end_ns) / 1e9 * stream.scale)
        robot = bool(stream.meta.get("robot"))
        if self.own_voice is not None:
            share = self.own_voice.overlap(utt.start_ns, utt.end_ns)
            if share > self.settings.own_voice.max_overlap:
                self._count("own_voice_ignored")
                if not robot and "intent" in stream.meta:
                    self._count("sim_truth.person_ignored")  # the simulated person spoke over the robot
                log.debug("speech: ignored an utterance %.0f %% inside the robot's own speech", 100 * share)
                return
        if robot:
            self._count("sim_truth.own_voice_heard")  # published: the robot took its own voice for the person's
        truth = stream.meta.get("intent")
        if truth is not None:
            top = utt.hypotheses[0] if utt.hypotheses else None
            outcome = "rejected" if top is None else ("right" if top.intent == truth else "wrong")
            self._count(f"sim_truth.{outcome}")
        self._emit(utt)

    def _count(self, key: str) -> None:
        self._svc.counters[key] += 1  # type: ignore[attr-defined]
