"""The ``wav`` audio source: WAV files played into the recogniser as if spoken, one after another.

The files start ``wav.start_after_s`` after the service and follow each other with ``wav.gap_s``
of silence (the recogniser's noise floor fills it), in world time: at a time scale of 20 a 2 s
file takes 0.1 s.
Each file is read on the recogniser's thread; one that is not audio is reported and skipped.
"""

from __future__ import annotations

import time

import numpy as np

from common.config import ConfigError
from services.speech.audio import RATE, AudioError, parse_wav, read_wav
from services.speech.config import SpeechSettings
from services.speech.sources.base import AudioHost, AudioSource, Chunk, Stream


class WavSource(AudioSource):
    """Plays ``wav.files``."""

    name = "wav"

    def __init__(self, host: AudioHost, settings: SpeechSettings, seed: int = 0) -> None:
        """Args:
        host: The recogniser.
        settings: Speech settings (``wav``).
        seed: Unused.

        Raises:
            ConfigError: If no file is given or a file does not exist.
        """
        super().__init__(host, settings, seed)
        self.files = list(settings.wav.files)
        if not self.files:
            raise ConfigError("speech.source wav needs speech.wav.files")
        missing = [str(f) for f in self.files if not f.is_file()]
        if missing:
            raise ConfigError(f"speech.wav.files not found: {missing}")
        self.played = 0

    def start(self) -> None:
        """Queue every file, each as its own stream, spaced by its length and the gap."""
        scale = self.host.clock.time_scale
        t_ns = time.time_ns() + int(self.settings.wav.start_after_s / scale * 1e9)
        for path in self.files:
            try:
                raw = path.read_bytes()
                if not raw:
                    raise AudioError("empty", "the file is empty (0 bytes)")
                rate, channels, width, data = parse_wav(raw)
                seconds = len(data) // (channels * width) / rate
            except AudioError as exc:
                self.host.source_error(exc.code, f"{path}: {exc}")
                continue
            except OSError as exc:
                self.host.source_error("not_audio", f"{path}: cannot be read ({exc})")
                continue
            gap = np.zeros(int(self.settings.wav.gap_s * RATE), np.float32)
            stream = Stream.new(t_ns, scale, file=str(path))
            self.host.submit(Chunk(stream, lambda p=path, g=gap: np.concatenate([read_wav(p).samples, g]), end=True))
            t_ns += int((seconds + self.settings.wav.gap_s) / scale * 1e9)
            self.played += 1

    def notes(self) -> list[str]:
        """How many files were queued."""
        return [f"wav: {self.played} of {len(self.files)} files queued"]

