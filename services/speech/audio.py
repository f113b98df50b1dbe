"""Audio as the recogniser wants it: 16 kHz mono float samples in [-1, 1], checked and resampled.

Everything that enters the recogniser (a WAV file, a microphone block, synthesised speech) comes
through here, so a file that is not audio, is silent or clipped, or has the wrong rate or channel
count gets one clear error or is converted, in one place.
"""

from __future__ import annotations

import math
import wave
from dataclasses import dataclass
from pathlib import Path

import numpy as np

RATE = 16_000
"""The recogniser's sample rate (the en-us acoustic model's)."""

_RESAMPLE_ZEROS = 16
_KAISER_BETA = 8.6


class AudioError(ValueError):
    """Audio that cannot be used; ``code`` says why (``not_audio``, ``silent``, ``empty``, ...)."""

    def __init__(self, code: str, message: str) -> None:
        super().__init__(message)
        self.code = code


@dataclass(frozen=True)
class Audio:
    """Mono samples at :data:`RATE`, with what was done to them on the way.

    Parameters:
        samples: float32 samples in [-1, 1].
        source_rate: The rate the audio came at (resampled when it differs).
        source_channels: The channel count it came with (averaged to mono).
        clipped_fraction: Share of samples at full scale in the input (a warning above 0.1 %).
    """

    samples: np.ndarray
    source_rate: int = RATE
    source_channels: int = 1
    clipped_fraction: float = 0.0

    @property
    def duration_s(self) -> float:
        """Length in seconds."""
        return len(self.samples) / RATE

    def warnings(self) -> list[str]:
        """Conversions and doubts worth telling the user about."""
        out = []
        if self.source_rate != RATE:
            out.append(f"resampled from {self.source_rate} Hz to {RATE} Hz")
        if self.source_channels != 1:
            out.append(f"mixed {self.source_channels} channels down to mono")
        if self.clipped_fraction > 0.001:
            out.append(f"clipped: {self.clipped_fraction:.1%} of samples at full scale")
        return out


MAX_RATE = 384_000
"""The highest sample rate accepted (the highest audio interfaces offer); above it a header is junk."""

_PCM = 0x0001
_EXTENSIBLE = 0xFFFE
_GUID_TAIL = bytes.fromhex("000000001000800000aa00389b71")
"""The KSDATAFORMAT_SUBTYPE GUID after its first two bytes (the format tag: 1 is PCM)."""


def read_wav(source: str | Path | bytes) -> Audio:
    """Read a PCM WAV file (8/16/24/32-bit, any rate, any channels) as :class:`Audio`.

    Both the plain PCM header and ``WAVE_FORMAT_EXTENSIBLE`` with the PCM subformat (what sox and
    ffmpeg write for 24-bit or more than two channels) are read.

    Args:
        source: A path, or the bytes of a file.

    Raises:
        AudioError: ``not_found``, ``not_audio`` (not a PCM WAV file, or an impossible format),
            ``empty`` or ``silent``.
    """
    try:
        raw = source if isinstance(source, bytes) else Path(source).read_bytes()
    except FileNotFoundError:
        raise AudioError("not_found", f"no such file: {source}") from None
    except IsADirectoryError:
        raise AudioError("not_audio", f"{source} is a directory, not a WAV file") from None
    if not raw:
        raise AudioError("empty", "the file is empty (0 bytes)")
    rate, channels, width, data = parse_wav(raw)
    return from_pcm(data, rate, channels, width)


def parse_wav(raw: bytes) -> tuple[int, int, int, bytes]:
    """The format and sample bytes of a PCM WAV file: ``(rate, channels, width in bytes, data)``.

    Chunks are walked from the RIFF header (odd-sized ones padded, unknown ones skipped, the first
    ``fmt `` and ``data`` kept); a data chunk longer than the file (a recording that was not
    closed) is read as far as it goes.

    Raises:
        AudioError: ``not_audio``, naming what is wrong.
    """
    if len(raw) < 12 or raw[:4] != b"RIFF" or raw[8:12] != b"WAVE":
        raise AudioError("not_audio", "not a PCM WAV file (no RIFF/WAVE header)")
    fmt: bytes | None = None
    data: bytes | None = None
    pos = 12
    while pos + 8 <= len(raw):
        cid, size = raw[pos:pos + 4], int.from_bytes(raw[pos + 4:pos + 8], "little")
        if cid == b"fmt " and fmt is None:
            fmt = raw[pos + 8:pos + 8 + size]
        elif cid == b"data" and data is None:
            data = raw[pos + 8:pos + 8 + size]
        pos += 8 + size + (size & 1)
    if fmt is None:
        raise AudioError("not_audio", "not a PCM WAV file (no fmt chunk)")
    if len(fmt) < 16:
        raise AudioError("not_audio", f"not a PCM WAV file (fmt chunk of {len(fmt)} bytes, 16 needed)")
    tag = int.from_bytes(fmt[0:2], "little")
    channels = int.from_bytes(fmt[2:4], "little")
    rate = int.from_bytes(fmt[4:8], "little")
    block = int.from_bytes(fmt[12:14], "little")
    bits = int.from_bytes(fmt[14:16], "little")
    if tag == _EXTENSIBLE:
        if len(fmt) < 40:
            raise AudioError("not_audio", f"not a PCM WAV file (extensible fmt chunk of {len(fmt)} bytes, 40 needed)")
        sub = fmt[24:40]
        if sub[2:] != _GUID_TAIL:
            raise AudioError("not_audio", "unsupported WAV format: extensible with an unknown subformat")
        tag = int.from_bytes(sub[:2], "little")
    if tag != _PCM:
        what = "IEEE float" if tag == 3 else f"format tag 0x{tag:04x}"
        raise AudioError("not_audio", f"unsupported WAV format: {what} (only integer PCM is read)")
    width = block // channels if channels else 0
    if channels < 1 or width not in (1, 2, 3, 4) or block != width * channels or bits > 8 * width:
        raise AudioError("not_audio", f"unsupported WAV format: {bits}-bit in {block}-byte frames, "
                                      f"{channels} channels")
    if not 4000 <= rate <= MAX_RATE:
        raise AudioError("not_audio", f"unsupported WAV format: a sample rate of {rate} Hz "
                                      f"(4000 to {MAX_RATE} Hz are read)")
    if data is None:
        raise AudioError("empty", "no audio samples (no data chunk)")
    return rate, channels, width, data


def from_pcm(data: bytes, rate: int, channels: int = 1, width: int = 2) -> Audio:
    """Interleaved little-endian PCM bytes as :class:`Audio` (mono, :data:`RATE`).

    Raises:
        AudioError: ``empty`` (no whole frame) or ``silent`` (no signal at all).
    """
    frame = channels * width
    data = data[: len(data) // frame * frame]
    if not data:
        raise AudioError("empty", "no audio samples")
    if width == 1:
        x = (np.frombuffer(data, np.uint8).astype(np.float32) - 128.0) / 128.0
    elif width == 3:
        b = np.frombuffer(data, np.uint8).reshape(-1, 3).astype(np.int32)
        v = b[:, 0] | (b[:, 1] << 8) | (b[:, 2] << 16)
        x = (np.where(v >= 1 << 23, v - (1 << 24), v) / float(1 << 23)).astype(np.float32)
    else:
        dtype = np.int16 if width == 2 else np.int32
        x = (np.frombuffer(data, f"<{np.dtype(dtype).char}").astype(np.float64) / float(1 << (8 * width - 1))).astype(np.float32)
    x = x.reshape(-1, channels)
    return from_samples(x, rate)


def from_samples(x: np.ndarray, rate: int) -> Audio:
    """Float samples in [-1, 1] (``(n,)`` or ``(n, channels)``) as :class:`Audio`.

    Raises:
        AudioError: ``empty``, ``not_audio`` (NaN or infinite samples) or ``silent``.
    """
    x = np.asarray(x, dtype=np.float32)
    channels = 1 if x.ndim == 1 else x.shape[1]
    if x.size == 0:
        raise AudioError("empty", "no audio samples")
    if not np.all(np.isfinite(x)):
        raise AudioError("not_audio", "samples are not finite numbers")
    clipped = float(np.mean(np.abs(x) >= 0.999))
    mono = x if x.ndim == 1 else x.mean(axis=1)
    if float(np.max(np.abs(mono - np.median(mono)))) < 1e-4:
        raise AudioError("silent", "the audio is silent (no signal above -80 dBFS)")
    if rate != RATE:
        mono = resample(mono, rate, RATE)
    return Audio(np.clip(mono, -1.0, 1.0).astype(np.float32), rate, channels, clipped)


def resample(x: np.ndarray, src: int, dst: int) -> np.ndarray:
    """Band-limited resampling (Kaiser-windowed sinc) of mono samples from ``src`` to ``dst`` Hz."""
    if src == dst:
        return np.asarray(x, dtype=np.float32)
    r = Resampler(src, dst)
    return np.concatenate([r.process(x), r.flush()])


class Resampler:
    """Streaming band-limited resampler: blocks in, blocks out, no seams between blocks."""

    def __init__(self, src: int, dst: int) -> None:
        """Args:
        src: Input rate (Hz).
        dst: Output rate (Hz).
        """
        g = math.gcd(src, dst)
        self.up, self.down = dst // g, src // g
        fc = min(1.0, dst / src)
        self.half = int(math.ceil(_RESAMPLE_ZEROS / fc))
        self._taps = np.arange(-self.half + 1, self.half + 1)
        # output n sits at input position n * down / up: its fractional part repeats every `up` outputs
        frac = (np.arange(self.up) * self.down % self.up) / self.up
        t = frac[:, None] - self._taps[None, :]
        window = np.i0(_KAISER_BETA * np.sqrt(np.clip(1.0 - (t / self.half) ** 2, 0.0, None))) / np.i0(_KAISER_BETA)
        self._bank = (fc * np.sinc(fc * t) * window).astype(np.float32)
        self._buf = np.zeros(self.half, np.float32)  # input from absolute index -half
        self._buf_start = -self.half
        self._next = 0
        self._seen = 0

    def process(self, x: np.ndarray) -> np.ndarray:
        """Resample the next block; returns the outputs whose inputs are all known."""
        x = np.asarray(x, dtype=np.float32).reshape(-1)
        self._buf = np.concatenate([self._buf, x])
        self._seen += len(x)
        return self._emit(self._seen)

    def flush(self) -> np.ndarray:
        """The remaining outputs (the input is zero after its end)."""
        n_total = self._seen * self.up // self.down
        self._buf = np.concatenate([self._buf, np.zeros(self.half + 1, np.float32)])
        out = self._emit(self._seen + self.half + 1, limit=n_total)
        return out

    def _emit(self, known: int, limit: int | None = None) -> np.ndarray:
        # output n needs inputs up to floor(n * down / up) + half
        last = (known - self.half) * self.up // self.down
        if (known - self.half) * self.up % self.down == 0:
            last -= 1
        stop = last + 1 if limit is None else min(last + 1, limit)
        if stop <= self._next:
            return np.zeros(0, np.float32)
        out = np.empty(stop - self._next, np.float32)
        step = 16_384
        for lo in range(self._next, stop, step):
            n = np.arange(lo, min(stop, lo + step))
            idx = (n * self.down // self.up)[:, None] + self._taps[None, :] - self._buf_start
            out[lo - self._next:lo - self._next + len(n)] = np.einsum("ij,ij->i", self._buf[idx], self._bank[n % self.up])
        self._next = stop
        keep_from = self._next * self.down // self.up - self.half + 1
        drop = keep_from - self._buf_start
        if drop > 0:
            self._buf = self._buf[drop:]
            self._buf_start = keep_from
        return out


def to_int16(x: np.ndarray) -> np.ndarray:
    """Float samples as int16 PCM (clipped)."""
    return (np.clip(x, -1.0, 1.0) * 32767.0).round().astype(np.int16)


def write_wav(path: str | Path, x: np.ndarray, rate: int = RATE) -> None:
    """Write float mono samples as a 16-bit PCM WAV file."""
    with wave.open(str(path), "wb") as w:
        w.setnchannels(1)
        w.setsampwidth(2)
        w.setframerate(rate)
        w.writeframes(to_int16(x).tobytes())


def speech_bounds(x: np.ndarray, rel_db: float = -35.0, frame: int = 160) -> tuple[int, int]:
    """First and last sample of the frames within ``rel_db`` of the loudest 10 ms frame.

    Meant for clean synthesised speech, to know where it truly starts and ends.
    """
    n = len(x) // frame
    if n == 0:
        return 0, len(x)
    energy = np.square(x[: n * frame].astype(np.float64)).reshape(n, frame).mean(axis=1)
    loud = np.nonzero(energy >= energy.max() * 10 ** (rel_db / 10))[0]
    return int(loud[0] * frame), int((loud[-1] + 1) * frame)
