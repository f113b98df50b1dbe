"""Speech synthesis with espeak-ng, for the simulated person and the synthetic corpus.

espeak-ng (Debian package ``espeak-ng``) is run as a subprocess. Its output is resampled to the
recogniser's 16 kHz and cached outside the repository (``~/.cache/brian/speech/tts`` by default),
keyed by text, voice and espeak-ng version, so a game or a test run synthesises each sentence
once per voice.
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import tempfile
from dataclasses import dataclass
from functools import cache
from pathlib import Path

import numpy as np

from common.config import xdg_home
from services.speech.audio import RATE, AudioError, read_wav, write_wav

_CACHE_FORMAT = "1"


class SynthesisError(RuntimeError):
    """espeak-ng is missing or failed."""


@dataclass(frozen=True)
class Voice:
    """An espeak-ng voice with its speaking rate and pitch.

    Parameters:
        name: espeak-ng voice, with an optional variant (``en-gb+f3``).
        wpm: Words per minute (espeak-ng ``-s``).
        pitch: 0-99 (espeak-ng ``-p``).
    """

    name: str
    wpm: int = 160
    pitch: int = 50

    @classmethod
    def parse(cls, spec: str) -> Voice:
        """A voice from ``"name"`` or ``"name/wpm/pitch"`` (``"en-gb+f3/140/65"``)."""
        parts = spec.split("/")
        if not parts[0] or len(parts) > 3:
            raise ValueError(f"voice {spec!r}: expected name[/wpm[/pitch]]")
        wpm = int(parts[1]) if len(parts) > 1 else 160
        pitch = int(parts[2]) if len(parts) > 2 else 50
        if not 80 <= wpm <= 450 or not 0 <= pitch <= 99:
            raise ValueError(f"voice {spec!r}: wpm must be 80-450 and pitch 0-99")
        return cls(parts[0], wpm, pitch)

    def __str__(self) -> str:
        return f"{self.name}/{self.wpm}/{self.pitch}"


def default_cache_dir() -> Path:
    """``$XDG_CACHE_HOME/brian`` (``~/.cache/brian``)."""
    return xdg_home("XDG_CACHE_HOME", ".cache") / "brian"


@cache
def espeak_version() -> str:
    """The installed espeak-ng's version line.

    Raises:
        SynthesisError: If espeak-ng is not installed.
    """
    exe = shutil.which("espeak-ng")
    if exe is None:
        raise SynthesisError("espeak-ng is not installed (Debian package espeak-ng)")
    out = subprocess.run([exe, "--version"], capture_output=True, text=True, check=False)
    return out.stdout.strip()


class Synthesiser:
    """Text to 16 kHz speech with a cache on disk."""

    def __init__(self, cache_dir: Path | None = None) -> None:
        """Args:
        cache_dir: Root of the cache (``<cache_dir>/speech/tts``); default :func:`default_cache_dir`.
        """
        self.dir = (cache_dir or default_cache_dir()) / "speech" / "tts"
        self.hits = 0
        self.misses = 0

    def key(self, text: str, voice: Voice) -> str:
        """The cache key of a sentence in a voice."""
        blob = "\n".join([_CACHE_FORMAT, espeak_version(), str(RATE), str(voice), text])
        return hashlib.sha256(blob.encode()).hexdigest()[:24]

    def speak(self, text: str, voice: Voice) -> np.ndarray:
        """Float samples at 16 kHz of ``text`` said in ``voice`` (with espeak's own edges).

        Raises:
            SynthesisError: If espeak-ng is missing or produces no audio.
        """
        path = self.dir / f"{self.key(text, voice)}.wav"
        if path.exists():
            try:
                samples = read_wav(path).samples
                self.hits += 1
                return samples
            except AudioError:
                path.unlink(missing_ok=True)  # a torn write from a killed process: make it again
        samples = self._run(text, voice)
        self.misses += 1
        self.dir.mkdir(parents=True, exist_ok=True)
        fd, tmp = tempfile.mkstemp(dir=self.dir, suffix=".tmp")
        os.close(fd)
        write_wav(tmp, samples)
        os.replace(tmp, path)
        # what the cache holds (16-bit), so a run gives the same audio whether or not it hit the cache
        return read_wav(path).samples

    def _run(self, text: str, voice: Voice) -> np.ndarray:
        espeak_version()
        with tempfile.TemporaryDirectory() as d:
            out = Path(d) / "out.wav"
            cmd = ["espeak-ng", "-v", voice.name, "-s", str(voice.wpm), "-p", str(voice.pitch), "-w", str(out), text]
            proc = subprocess.run(cmd, capture_output=True, text=True, check=False, timeout=30)
            if proc.returncode != 0 or not out.exists():
                raise SynthesisError(f"espeak-ng failed for voice {voice}: {proc.stderr.strip() or proc.returncode}")
            try:
                return read_wav(out).samples
            except AudioError as exc:
                raise SynthesisError(f"espeak-ng gave no usable audio for {text!r} in {voice}: {exc}") from None
