"""Streaming recognition: voice-activity detection, endpointing and incremental decoding.

Audio comes in blocks of any size and is cut into 30 ms frames that pocketsphinx's WebRTC-style
:class:`Vad` classifies. Speech starts when most of a short window is speech; the window is
handed to the decoder as pre-roll and every later frame is decoded as it arrives, so the decoder
never lags the input. Speech ends by one of two rules:

* **grammar-aware early end**: after ``early_end_s`` of non-speech, if the decoder's current best
  path is a complete sentence of the grammar that no longer sentence extends ("where is the
  other cat", not "yes", which "yes please" extends);
* **window end**: most of the last ``end_window_s`` is non-speech (any speech at all).

pocketsphinx's own ``Endpointer`` is not used because its output lags its input by its window,
which would put the decoder 0.3 s behind and rule out the early end.
"""

from __future__ import annotations

import time
from collections import deque
from dataclasses import dataclass

import numpy as np

from services.speech.audio import RATE, to_int16
from services.speech.decoder import GrammarDecoder, RawResult

FRAME = 480
"""Samples per VAD frame (30 ms)."""
FRAME_S = FRAME / RATE


@dataclass(frozen=True)
class EndpointSettings:
    """Endpointing parameters (seconds are of audio).

    Parameters:
        vad_mode: VAD aggressiveness, 0 (loose) to 3 (strict); 3 keeps white noise at 10 dB SNR
            from counting as speech.
        start_window_s: Window deciding that speech started.
        start_ratio: Share of it that must be speech.
        end_window_s: Window of the window end rule.
        end_ratio: Share of it that must be non-speech.
        early_end_s: Non-speech after a complete, non-extensible sentence that ends it.
        max_speech_s: Longer speech is cut and marked truncated (no game sentence lasts that
            long: it is someone else talking, or a television).
    """

    vad_mode: int = 3
    start_window_s: float = 0.21
    start_ratio: float = 0.7
    end_window_s: float = 0.3
    end_ratio: float = 0.9
    early_end_s: float = 0.15
    max_speech_s: float = 8.0


@dataclass(frozen=True)
class Segment:
    """One speech segment found in the stream and what the decoder made of it.

    Parameters:
        start_s: Start of speech (stream seconds).
        end_s: End of speech: the start of the non-speech run that ended it.
        endpoint_s: Stream position when the end was decided (audio consumed by then).
        raw: The decoder's result.
        rule: ``early`` or ``window`` (which end rule fired), ``max_length`` or ``end_of_stream``.
        finish_s: Wall seconds spent closing the utterance after the endpoint.
        decode_cpu_s: CPU seconds spent decoding the segment.
    """

    start_s: float
    end_s: float
    endpoint_s: float
    raw: RawResult
    rule: str
    finish_s: float = 0.0
    decode_cpu_s: float = 0.0

    @property
    def truncated(self) -> bool:
        """The segment was cut at the length limit."""
        return self.rule == "max_length"


class StreamingRecognizer:
    """Feeds a 16 kHz mono stream through the VAD and endpointing into the grammar decoder."""

    def __init__(self, decoder: GrammarDecoder, settings: EndpointSettings | None = None,
                 floor_dbfs: float | None = -60.0, seed: int = 0, fresh_channel: bool = True) -> None:
        """Args:
        decoder: The grammar decoder.
        settings: Endpointing parameters.
        floor_dbfs: Level of a white noise floor added to the input, ``None`` for none. Digital
            silence makes pocketsphinx truncate words even with dither on; a real
            microphone always has a floor, files and synthesis may not.
        seed: Seed of the floor's noise.
        fresh_channel: Reset the decoder's channel state (cepstral mean, noise estimate); False
            carries on from the previous stream (the same microphone or room).
        """
        from pocketsphinx import Vad

        self.decoder = decoder
        self.settings = s = settings or EndpointSettings()
        self._vad = Vad(s.vad_mode, RATE, FRAME_S)
        if self._vad.frame_bytes != 2 * FRAME:
            raise RuntimeError(f"pocketsphinx Vad frame is {self._vad.frame_bytes} bytes, expected {2 * FRAME}")
        self._n_start = max(1, round(s.start_window_s / FRAME_S))
        self._n_end = max(1, round(s.end_window_s / FRAME_S))
        self._n_early = max(1, round(s.early_end_s / FRAME_S))
        self._floor = None if floor_dbfs is None else 10 ** (floor_dbfs / 20)
        self._rng = np.random.default_rng(seed)
        self._complete = _complete_sentences(decoder)
        if fresh_channel:
            decoder.reset_channel()
        self._pending = np.zeros(0, np.int16)
        self._frames = 0
        self._ring: deque[tuple[bytes, bool]] = deque(maxlen=self._n_start)
        self._recent: deque[bool] = deque(maxlen=self._n_end)
        self._in_speech = False
        self._start_s = 0.0
        self._speech_frames = 0
        self._trail = 0
        self._early_checked = False
        self._cpu = 0.0

    @property
    def position_s(self) -> float:
        """Stream seconds consumed so far."""
        return self._frames * FRAME_S

    @property
    def in_speech(self) -> bool:
        """Whether a segment is open."""
        return self._in_speech

    def feed(self, samples: np.ndarray) -> list[Segment]:
        """Add audio (float in [-1, 1] or int16) and return the segments it closed."""
        x = np.asarray(samples)
        if x.dtype == np.int16:
            x = x.astype(np.float32) / 32768.0
        x = x.astype(np.float32, copy=False)
        if self._floor is not None:
            x = x + self._floor * self._rng.standard_normal(len(x)).astype(np.float32)
        pcm = to_int16(x)
        buf = np.concatenate([self._pending, pcm]) if len(self._pending) else pcm
        n = len(buf) // FRAME
        self._pending = buf[n * FRAME:].copy()
        out: list[Segment] = []
        for i in range(n):
            seg = self._step(buf[i * FRAME:(i + 1) * FRAME].tobytes())
            if seg is not None:
                out.append(seg)
        return out

    def end(self) -> list[Segment]:
        """End of stream: close an open segment."""
        self._pending = np.zeros(0, np.int16)
        self._ring.clear()
        if not self._in_speech:
            return []
        return [self._close(self.position_s - self._trail * FRAME_S, "end_of_stream")]

    def _step(self, frame: bytes) -> Segment | None:
        speech = self._vad.is_speech(frame)
        self._frames += 1
        if not self._in_speech:
            self._ring.append((frame, speech))
            if sum(s for _, s in self._ring) < self.settings.start_ratio * self._n_start:
                return None
            first = next(i for i, (_, s) in enumerate(self._ring) if s)
            self._start_s = self.position_s - (len(self._ring) - first) * FRAME_S
            self._in_speech, self._speech_frames, self._trail, self._cpu = True, 0, 0, 0.0
            self._early_checked = False
            self._recent.clear()
            self.decoder.start()
            self._decode(b"".join(f for f, _ in self._ring))
            self._recent.extend(s for _, s in self._ring)
            self._ring.clear()
            return None
        self._decode(frame)
        self._recent.append(speech)
        if speech:
            self._trail, self._early_checked = 0, False
            self._speech_frames += 1
        else:
            self._trail += 1
        end_s = self.position_s - self._trail * FRAME_S
        if self._speech_frames * FRAME_S > self.settings.max_speech_s:
            return self._close(self.position_s, "max_length")
        if self._trail >= self._n_early and not self._early_checked:
            self._early_checked = True
            if self._final_sentence():
                return self._close(end_s, "early")
        if len(self._recent) == self._n_end and sum(not s for s in self._recent) >= self.settings.end_ratio * self._n_end:
            return self._close(end_s, "window")
        return None

    def _final_sentence(self) -> bool:
        words = self.decoder.partial()
        return bool(words) and self._complete.get(words, False)

    def _decode(self, pcm: bytes) -> None:
        t = time.process_time()
        self.decoder.feed(pcm)
        self._cpu += time.process_time() - t

    def _close(self, end_s: float, rule: str) -> Segment:
        t0, c0 = time.perf_counter(), time.process_time()
        raw = self.decoder.finish(nbest=rule != "max_length")  # cut at the limit: rejected whatever it says
        finish = time.perf_counter() - t0
        self._in_speech = False
        self._recent.clear()
        return Segment(self._start_s, end_s, self.position_s, raw, rule, finish, self._cpu + time.process_time() - c0)


def _complete_sentences(decoder: GrammarDecoder) -> dict[tuple[str, ...], bool]:
    """Each grammar sentence mapped to whether it is final (no longer sentence extends it)."""
    sentences = {w for w, _ in decoder.language.sentences()}
    prefixes = {s[:i] for s in sentences for i in range(1, len(s))}
    return {s: s not in prefixes for s in sentences}
