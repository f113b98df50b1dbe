"""The ``microphone`` audio source: live capture through PortAudio (``sounddevice``).

Needs Debian ``libportaudio2``. The device is chosen by index or by (part of its) name
(``speech.microphone.device``; ``python -m sounddevice`` lists devices). Capture is tried at
16 kHz and, if the device refuses, at its default rate with resampling. Blocks arrive on
PortAudio's thread and are only queued there. A device that is missing or fails is reported in
status and retried every few seconds, so plugging a USB microphone in later works (each retry
has PortAudio list the devices afresh). Audio is stamped with the wall time of the stream's
first sample plus the samples counted since; lost samples (an overflow) or a sound card's clock
drifting by ``RETIME_S`` start a new stream stamped afresh. A stream that
stops during capture (the device unplugged: PortAudio ends the stream, or simply stops calling
back) is noticed by a watchdog (the stream's finished callback, ``stream.active`` false, or no
block for ``STALL_S``), reported, closed and reopened on the same retry schedule.

The microphone's audio is real time whatever the time scale (a person talks at 1x).
"""

from __future__ import annotations

import logging
import math
import threading
import time
from collections import deque
from typing import Any

import numpy as np

from common.config import ConfigError
from services.speech.audio import RATE, Resampler
from services.speech.config import SpeechSettings
from services.speech.sources.base import AudioHost, AudioSource, Chunk, Stream

log = logging.getLogger(__name__)
RETRY_S = 5.0
"""Seconds between attempts to open a missing or failed device."""
WATCH_S = 1.0
"""Seconds between checks that the open stream still delivers audio."""
STALL_S = 2.0
"""A stream that delivered no block for this long has stopped (blocks come every ``block_s``)."""
LEVEL_BLOCKS = 2000
"""Blocks the input level is watched over (a minute at the default 30 ms)."""
CLIP_LEVEL = 0.999
"""A sample at or above this magnitude (of full scale) is clipped."""
RETIME_S = 0.1
"""Audio that is this far behind or ahead of the wall clock starts a new stream stamped afresh
(lost blocks, or a sound card's clock drifting from its nominal rate): well inside the 0.3 s
margin by which the own-voice gate tells the person from the robot."""


def _thread_timer(delay: float, fn: Any) -> threading.Timer:
    t = threading.Timer(delay, fn)
    t.daemon = True
    return t


def load_sounddevice() -> Any:
    """Import ``sounddevice``, turning a missing PortAudio into a clear error."""
    try:
        import sounddevice
    except (ImportError, OSError) as exc:
        raise ConfigError(f"speech.source microphone needs sounddevice and PortAudio (Debian libportaudio2): {exc}") from None
    return sounddevice


def input_devices(sd: Any) -> list[tuple[int, str, float]]:
    """``(index, name, default rate)`` of every device with input channels."""
    return [(i, d["name"], float(d["default_samplerate"])) for i, d in enumerate(sd.query_devices())
            if d.get("max_input_channels", 0) > 0]


def refresh_devices(sd: Any) -> None:
    """Have PortAudio list the devices again: it lists them once, when it is initialised, so a
    device plugged in later is seen only after this. Call it only with no stream open."""
    terminate, initialize = getattr(sd, "_terminate", None), getattr(sd, "_initialize", None)
    if terminate is None or initialize is None:
        return
    try:
        terminate()
    except Exception:  # noqa: BLE001 - not initialised (a failed earlier attempt): initialise anyway
        log.debug("microphone: PortAudio terminate failed", exc_info=True)
    initialize()


def find_device(sd: Any, wanted: int | str | None) -> tuple[int | None, str]:
    """The device index for a config value (None: the default input) and its name.

    Raises:
        ConfigError: No input device, or none matching ``wanted`` (the message lists them).
    """
    devices = input_devices(sd)
    if not devices:
        raise ConfigError("no audio input device (sounddevice lists none)")
    listing = "; ".join(f"{i}: {n}" for i, n, _ in devices)
    if wanted is None:
        default = sd.default.device[0] if isinstance(sd.default.device, (list, tuple)) else sd.default.device
        match = [d for d in devices if d[0] == default] or devices[:1]
        return match[0][0], match[0][1]
    if isinstance(wanted, int) or (isinstance(wanted, str) and wanted.isdigit()):
        idx = int(wanted)
        match = [d for d in devices if d[0] == idx]
    else:
        match = [d for d in devices if str(wanted).lower() in d[1].lower()]
    if not match:
        raise ConfigError(f"no input device matching {wanted!r}; input devices: {listing}")
    return match[0][0], match[0][1]


class MicrophoneSource(AudioSource):
    """Streams the microphone into the recogniser."""

    name = "microphone"

    def __init__(self, host: AudioHost, settings: SpeechSettings, seed: int = 0, sd: Any = None,
                 timer: Any = None, monotonic: Any = None, wall_ns: Any = None) -> None:
        """Args:
        host: The recogniser.
        settings: Speech settings (``microphone``).
        seed: Unused.
        sd: The ``sounddevice`` module (a fake in tests); imported when None.
        timer: Makes a timer, ``timer(delay_s, fn)`` with ``start()`` and ``cancel()``
            (default: a daemon ``threading.Timer``; tests run them by hand).
        monotonic: The clock of the stall check (default ``time.monotonic``).
        wall_ns: The wall clock audio is stamped with (default ``time.time_ns``).

        Raises:
            ConfigError: sounddevice or PortAudio is missing.
        """
        super().__init__(host, settings, seed)
        self.mic = settings.microphone
        self._sd = sd or load_sounddevice()
        self._timer = timer or _thread_timer
        self._monotonic = monotonic or time.monotonic
        self._wall_ns = wall_ns or time.time_ns
        self._frames = 0  # of the current audio stream, at the device's rate
        self._attempts = 0
        self._stream: Any = None
        self._audio: Stream | None = None
        self._resampler: Resampler | None = None
        self._lock = threading.Lock()
        self._closed = False
        self._retry: Any = None
        self._watch: Any = None
        self._finished = False
        self._generation = 0
        self._last_block = 0.0
        self.device_name: str | None = None
        self.rate: int | None = None
        self.problem: str | None = None
        self.overflows = 0
        self.retimed = 0
        self._levels: deque[tuple[float, float]] = deque(maxlen=LEVEL_BLOCKS)  # (peak, clipped share)
        self.blocks = 0
        self.lost = 0

    @property
    def hears_robot(self) -> bool:
        """True: the robot's loudspeaker is in the same room."""
        return True

    @property
    def real_time(self) -> bool:
        """True: a person talks, and a room echoes, at 1x."""
        return True

    def start(self) -> None:
        """Open the device (or report why not and retry later)."""
        try:
            self._open()
        except Exception as exc:  # noqa: BLE001 - no device, busy device, PortAudio error: retry
            self.problem = str(exc)
            log.warning("microphone: %s; retrying every %.0f s", exc, RETRY_S)
            self._schedule_retry()

    def _schedule_retry(self) -> None:
        with self._lock:
            if self._closed:
                return
            self._retry = self._timer(RETRY_S, self.start)
            self._retry.start()

    def _schedule_watch(self, delay: float | None = None) -> None:
        with self._lock:
            if self._closed or self._stream is None:
                return
            if self._watch is not None:
                self._watch.cancel()
            self._watch = self._timer(WATCH_S if delay is None else delay, self._check)
            self._watch.start()

    def _open(self) -> None:
        self._attempts += 1
        if self._attempts > 1:  # a retry: the device may have been plugged in since
            refresh_devices(self._sd)
        index, name = find_device(self._sd, self.mic.device)
        with self._lock:
            self._generation += 1
            generation = self._generation
        rates = [self.mic.samplerate] if self.mic.samplerate else [RATE, None]
        last: Exception | None = None
        for rate in rates:
            if rate is None:
                rate = int(self._sd.query_devices(index)["default_samplerate"])
            try:
                stream = self._sd.InputStream(device=index, samplerate=rate, channels=self.mic.channels,
                                              dtype="float32", blocksize=max(1, int(self.mic.block_s * rate)),
                                              callback=self._callback,
                                              finished_callback=lambda g=generation: self._on_finished(g))
                break
            except Exception as exc:  # noqa: BLE001 - PortAudio refuses the rate: try the next
                last = exc
        else:
            raise RuntimeError(f"cannot open {name!r}: {last}")
        with self._lock:
            if self._closed:
                stream.close()
                return
            self._resampler = Resampler(rate, RATE) if rate != RATE else None
            self._audio = Stream.new(self._wall_ns(), 1.0, f"microphone:{name}", device=name)
            self._frames = 0
            self._stream = stream
            self._finished = False
            self._last_block = self._monotonic()
            self.device_name, self.rate, self.problem = name, rate, None
        try:
            stream.start()
        except Exception as exc:  # noqa: BLE001 - a busy device: close what was opened, retry
            self._detach(stream)
            raise RuntimeError(f"cannot start {name!r}: {exc}") from None
        log.info("microphone: capturing from %r at %d Hz", name, rate)
        self._schedule_watch()

    def _detach(self, stream: Any) -> bool:
        """Close ``stream`` and end its audio stream, if it is still the one in use."""
        with self._lock:
            if stream is not self._stream:
                return False
            self._stream = None
            audio, self._audio = self._audio, None
        try:
            stream.stop()
        except Exception:  # noqa: BLE001 - stopping a vanished device: close it anyway
            log.debug("microphone: stop failed", exc_info=True)
        try:
            stream.close()
        except Exception:  # noqa: BLE001 - closing a vanished device must not fail the source
            log.exception("microphone: closing failed")
        if audio is not None:
            self.host.submit(Chunk(audio, None, end=True))
        return True

    def _on_finished(self, generation: int) -> None:
        # PortAudio's thread, after the stream ended (a device unplugged, or our own close):
        # the watchdog decides at once on another thread (closing a stream from its own
        # callback can deadlock PortAudio); a finish of an earlier stream is ignored
        with self._lock:
            if generation != self._generation:
                return
            self._finished = True
        self._schedule_watch(0.0)

    def _check(self) -> None:
        """The watchdog: a stream that ended or stalled is reported, closed and retried."""
        with self._lock:
            stream = self._stream
            if self._closed or stream is None:
                return
            quiet = self._monotonic() - self._last_block
        if self._finished or not getattr(stream, "active", True):
            why = "the stream stopped (device unplugged?)"
        elif quiet > STALL_S:
            why = f"no audio for {quiet:.1f} s (device unplugged?)"
        else:
            self._schedule_watch()
            return
        if not self._detach(stream):
            return
        self.lost += 1
        self.problem = f"{self.device_name!r}: {why}"
        log.warning("microphone: %s; closed, retrying every %.0f s", self.problem, RETRY_S)
        self._schedule_retry()

    def _callback(self, indata: np.ndarray, frames: int, time_info: Any, status: Any) -> None:
        lost = bool(status) and bool(getattr(status, "input_overflow", True))
        if status:
            self.overflows += 1
        x = np.asarray(indata, dtype=np.float32)
        if x.ndim == 2 and self.mic.use_channels is not None:
            x = x[:, self.mic.use_channels]
        if x.size:
            mag = np.abs(x)
            self._levels.append((float(mag.max()), float((mag >= CLIP_LEVEL).mean())))
        mono = x.mean(axis=1) if x.ndim == 2 else x
        if self._resampler is not None:
            mono = self._resampler.process(mono)
        self.blocks += 1
        self._last_block = self._monotonic()
        ended = None
        with self._lock:
            audio, rate = self._audio, self.rate
            if audio is None or not rate:
                return
            # An utterance's times are its stream's first sample plus the samples counted since:
            # if samples were lost, or the card's clock runs fast or slow, they would be wrong from
            # then on, so the stream ends and a new one starts at this block's wall time.
            now = self._wall_ns()
            block_ns = int(frames / rate * 1e9)
            off = now - (audio.origin_wall_ns + int((self._frames + frames) / rate * 1e9))
            if lost or abs(off) > RETIME_S * 1e9:
                ended, audio = audio, Stream.new(now - block_ns, 1.0, audio.channel, **audio.meta)
                self._audio, self._frames = audio, 0
                self.retimed += 1
            self._frames += frames
        if ended is not None:
            self.host.submit(Chunk(ended, None, end=True))
        self.host.submit(Chunk(audio, mono.copy()))

    def close(self) -> None:
        """Stop capturing."""
        with self._lock:
            self._closed = True
            for t in (self._retry, self._watch):
                if t is not None:
                    t.cancel()
            stream = self._stream
        if stream is not None:
            self._detach(stream)

    def notes(self) -> list[str]:
        """The device in use, or why there is none."""
        lost = f", lost {self.lost} times" if self.lost else ""
        if self.problem:
            return [f"microphone: {self.problem} (retrying every {RETRY_S:.0f} s{lost})"]
        retimed = f", re-timed {self.retimed} times" if self.retimed else ""
        notes = [f"microphone: {self.device_name!r} at {self.rate} Hz, {self.blocks} blocks, "
                 f"{self.overflows} overflows{retimed}{lost}"]
        levels = list(self._levels)
        if levels:
            peak = max(p for p, _ in levels)
            clipped = sum(c for _, c in levels) / len(levels)
            db = 20 * math.log10(peak) if peak > 0 else -math.inf
            notes[0] += f", peak {db:.0f} dBFS over the last {len(levels) * self.mic.block_s:.0f} s"
            if clipped > 0.001:
                notes.append(f"microphone: clipping ({clipped:.1%} of samples at full scale): lower the input "
                             "gain (alsamixer), or recognition rejects what it hears")
        return notes
