"""The voice: one worker thread that synthesises utterances and streams them to the audio sink.

The service loop asks for an utterance with :meth:`Voice.say` and gets the outcome through
``post`` (the service's ``call_soon_threadsafe``), so synthesis never blocks the loop and every
result is handled on the loop thread. :meth:`Voice.cancel` stops an utterance at once.
"""

from __future__ import annotations

import itertools
import logging
import queue
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field

import numpy as np

from services.actuation.speech.base import AudioSink, SpeechError, Synthesiser, VoiceParams

log = logging.getLogger(__name__)

LEVEL_HOP_S = 0.04
"""Loudness is measured every 40 ms of audio (the face's mouth follows it)."""


@dataclass
class SpeechResult:
    """How one utterance went.

    Attributes:
        job_id: The job it answers.
        sample_rate: Samples per second.
        samples: How many samples were produced.
        first_sample_ns: Wall time the first sample was handed to the sink (None if none was).
        synth_s: Wall seconds from the start of synthesis to its end.
        file: The WAV file written, if any.
        levels: Loudness 0-1 per :data:`LEVEL_HOP_S` of audio, relative to the utterance's loudest.
        cut_at_s: Set when the utterance was cut at the longest allowed speech.
        cancelled: The utterance was cancelled before it was complete.
        error: Why synthesis or output failed, if it did.
    """

    job_id: int
    sample_rate: int = 0
    samples: int = 0
    first_sample_ns: int | None = None
    synth_s: float = 0.0
    file: str | None = None
    levels: list[float] = field(default_factory=list)
    cut_at_s: float | None = None
    cancelled: bool = False
    error: str | None = None

    @property
    def audio_s(self) -> float:
        """Length of the audio in seconds."""
        return self.samples / self.sample_rate if self.sample_rate else 0.0


@dataclass
class SpeechJob:
    """One utterance to say."""

    id: int
    utterance_id: str
    text: str
    params: VoiceParams
    on_done: Callable[[SpeechJob, SpeechResult], None]
    cancelled: threading.Event = field(default_factory=threading.Event)
    progressed: float | None = None
    """``time.monotonic()`` when the synthesiser last handed over audio (None: not yet)."""


class Voice:
    """Synthesiser plus audio sink behind one worker thread."""

    def __init__(self, synth: Synthesiser, sink: AudioSink, post: Callable[[Callable[[], None]], None],
                 max_speech_s: float) -> None:
        """Args:
        synth: The speech synthesiser.
        sink: Where the audio goes.
        post: Runs a callable on the service loop (thread-safe).
        max_speech_s: Longer speech is cut here.
        """
        self.synth = synth
        self.sink = sink
        self._post = post
        self._max_s = max_speech_s
        self._jobs: queue.SimpleQueue[SpeechJob | None] = queue.SimpleQueue()
        self._ids = itertools.count(1)
        self._lock = threading.Lock()
        self._running: SpeechJob | None = None
        self._thread: threading.Thread | None = None

    def say(self, utterance_id: str, text: str, params: VoiceParams,
            on_done: Callable[[SpeechJob, SpeechResult], None]) -> SpeechJob:
        """Queue an utterance; ``on_done(job, result)`` runs on the loop when it has ended."""
        job = SpeechJob(next(self._ids), utterance_id, text, params, on_done)
        if self._thread is None:
            self._thread = threading.Thread(target=self._work, name="actuation-voice", daemon=True)
            self._thread.start()
        self._jobs.put(job)
        return job

    def cancel(self, job: SpeechJob) -> None:
        """Stop ``job`` now: abort its synthesis and silence the output (callable from any thread)."""
        job.cancelled.set()
        with self._lock:
            if self._running is job:
                self.synth.abort()
        self.sink.halt()

    def close(self) -> None:
        """Abort what is under way, end the worker and release the synthesiser and sink."""
        with self._lock:
            running = self._running
        if running is not None:
            self.cancel(running)
        if self._thread is not None:
            self._jobs.put(None)
            self._thread.join(timeout=5)
            self._thread = None
        self.synth.close()
        self.sink.close()

    def _work(self) -> None:
        while True:
            job = self._jobs.get()
            if job is None:
                return
            with self._lock:
                self._running = job
            try:
                result = self._speak(job)
            except BaseException as exc:  # noqa: BLE001 - the worker must outlive any one utterance
                log.exception("speech worker fault")
                result = SpeechResult(job.id, error=f"{type(exc).__name__}: {exc}")
            with self._lock:
                self._running = None
            self._post(lambda j=job, r=result: j.on_done(j, r))

    def _speak(self, job: SpeechJob) -> SpeechResult:
        res = SpeechResult(job.id)
        if job.cancelled.is_set():
            res.cancelled = True
            return res
        t0 = time.perf_counter()
        rms: list[float] = []
        tail = np.zeros(0, dtype=np.int16)
        began = False
        chunks = None
        try:
            rate, chunks = self.synth.stream(job.text, job.params)
            res.sample_rate = rate
            limit = int(self._max_s * rate)
            hop = max(1, int(LEVEL_HOP_S * rate))
            self.sink.begin(job.utterance_id, rate)
            began = True
            for chunk in chunks:
                if job.cancelled.is_set():
                    res.cancelled = True
                    break
                if res.samples + len(chunk) > limit:
                    chunk = chunk[: limit - res.samples]
                    res.cut_at_s = self._max_s
                if len(chunk):
                    job.progressed = time.monotonic()
                    self.sink.write(chunk)
                    if res.first_sample_ns is None:
                        res.first_sample_ns = time.time_ns()
                    res.samples += len(chunk)
                    tail = np.concatenate([tail, chunk])
                    whole = len(tail) - len(tail) % hop
                    if whole:
                        blocks = tail[:whole].astype(np.float32).reshape(-1, hop)
                        rms.extend(np.sqrt(np.mean(blocks * blocks, axis=1)).tolist())
                        tail = tail[whole:]
                if res.cut_at_s is not None:
                    self.synth.abort()
                    break
            if job.cancelled.is_set():
                res.cancelled = True
            elif res.samples == 0:
                raise SpeechError("the synthesiser produced no audio for the line")
        except SpeechError as exc:
            res.error = str(exc)
        except Exception as exc:  # noqa: BLE001 - a fault fails this utterance, not the voice
            log.exception("speech output failed")
            res.error = f"{type(exc).__name__}: {exc}"
        finally:
            close = getattr(chunks, "close", None)
            if close is not None:
                try:
                    close()
                except Exception as exc:  # noqa: BLE001
                    res.error = res.error or f"synthesiser: {exc}"
            if began:
                try:
                    res.file = self.sink.end()
                except Exception as exc:  # noqa: BLE001
                    res.error = res.error or f"audio output: {exc}"
        res.synth_s = time.perf_counter() - t0
        if rms:
            top = max(rms) or 1.0
            res.levels = [round(min(1.0, r / top), 3) for r in rms]
        return res
