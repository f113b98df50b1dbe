"""The ``espeak`` synthesiser: espeak-ng (Debian package ``espeak-ng``) as a child process.

espeak-ng is GPL-3 and runs as a separate program, so nothing of it is linked into ours. It
writes a WAV stream to standard output as it synthesises, which we read chunk by chunk: the
first samples arrive long before the whole utterance is done.
"""

from __future__ import annotations

import os
import shutil
import signal
import struct
import subprocess
import threading
from collections.abc import Iterator

import numpy as np

from services.actuation.config import ActuationSettings
from services.actuation.speech.base import SpeechError, VoiceParams

_READ = 8192


class EspeakSynthesiser:
    """espeak-ng with rate, pitch and volume per utterance."""

    name = "espeak"

    def __init__(self, settings: ActuationSettings) -> None:
        """Args:
        settings: Actuation settings (``espeak_voice``).

        Raises:
            SpeechError: if the ``espeak-ng`` program is not installed, or has no such voice.
        """
        exe = shutil.which("espeak-ng")
        if exe is None:
            raise SpeechError("tts 'espeak' needs the espeak-ng program (Debian package espeak-ng); it is not on PATH")
        self.exe = exe
        self.voice = settings.espeak_voice
        self._lock = threading.Lock()
        self._proc: subprocess.Popen[bytes] | None = None
        self._aborted: subprocess.Popen[bytes] | None = None
        self._check_voice()

    def _check_voice(self) -> None:
        """Say one word with the configured voice, so that a voice espeak-ng lacks is an error at
        start rather than at the robot's first line."""
        try:
            done = subprocess.run([self.exe, "-q", "-v", self.voice, "a"], capture_output=True, timeout=10)
        except (OSError, subprocess.TimeoutExpired) as exc:
            raise SpeechError(f"cannot run espeak-ng: {exc}") from None
        if done.returncode != 0:
            said = (done.stderr or done.stdout).decode(errors="replace").strip()[:200]
            raise SpeechError(f"espeak-ng cannot speak with voice {self.voice!r} (actuation.espeak_voice; "
                              f"`espeak-ng --voices` lists them): {said or f'exit {done.returncode}'}")

    def stream(self, text: str, params: VoiceParams) -> tuple[int, Iterator[np.ndarray]]:
        """Start espeak-ng on ``text``; returns its sample rate and the PCM chunks."""
        cmd = [self.exe, "--stdout", "--stdin", "-v", self.voice, "-s", str(params.rate), "-p", str(params.pitch),
               "-a", str(params.volume)]
        try:
            # Its own process group: an abort kills whatever it started too (a wrapper's child
            # holding the pipe open would otherwise block the voice).
            proc = subprocess.Popen(cmd, stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.PIPE,
                                    start_new_session=True)
        except OSError as exc:
            raise SpeechError(f"cannot run espeak-ng: {exc}") from None
        with self._lock:
            self._proc = proc
        assert proc.stdin is not None and proc.stdout is not None
        try:
            # Text goes through stdin so that an utterance starting with "-" is not an option.
            proc.stdin.write(text.encode("utf-8"))
            proc.stdin.close()
            rate, leftover = _read_header(proc.stdout)
        except (OSError, SpeechError) as exc:
            _, stderr = self._reap(proc)
            raise SpeechError(f"espeak-ng produced no audio: {exc}; {stderr}") from None
        return rate, _Chunks(self, proc, leftover)

    def _read(self, proc: subprocess.Popen[bytes], leftover: bytes) -> Iterator[np.ndarray]:
        assert proc.stdout is not None
        pending = leftover
        try:
            while True:
                data = proc.stdout.read1(_READ)
                if not data:
                    break
                pending += data
                usable = len(pending) - len(pending) % 2
                if usable:
                    yield np.frombuffer(pending[:usable], dtype="<i2").astype(np.int16, copy=False)
                    pending = pending[usable:]
        except GeneratorExit:
            self._kill(proc)
            raise
        finally:
            code, stderr = self._reap(proc)
        if code and self._aborted is not proc:  # a signal (a crash, the OOM killer) is a negative code
            how = f"was killed by signal {-code}" if code < 0 else f"exited with {code}"
            raise SpeechError(f"espeak-ng {how} part-way through the utterance: {stderr}")

    def _kill(self, proc: subprocess.Popen[bytes]) -> None:
        if proc.poll() is None:
            try:
                os.killpg(proc.pid, signal.SIGKILL)
            except (ProcessLookupError, PermissionError):
                proc.kill()

    def _reap(self, proc: subprocess.Popen[bytes]) -> tuple[int, str]:
        """Wait for ``proc`` (killing it after 5 s) and close its pipes; its exit code, and what it
        wrote to stderr if that is not 0."""
        with self._lock:
            if self._proc is proc:
                self._proc = None
        try:
            code = proc.wait(timeout=5)
        except subprocess.TimeoutExpired:
            self._kill(proc)
            code = proc.wait()
        stderr = self._stderr(proc) if code else ""
        for pipe in (proc.stdout, proc.stderr):
            if pipe is not None:
                pipe.close()
        return code, stderr

    @staticmethod
    def _stderr(proc: subprocess.Popen[bytes]) -> str:
        try:
            return (proc.stderr.read() if proc.stderr else b"").decode(errors="replace").strip()[:200]
        except (OSError, ValueError):
            return ""

    def abort(self) -> None:
        """Kill the espeak-ng process of the utterance under way, if any."""
        with self._lock:
            proc = self._proc
            self._aborted = proc
        if proc is not None:
            self._kill(proc)

    def close(self) -> None:
        """Abort whatever is under way."""
        self.abort()


class _Chunks:
    """The PCM chunks of one utterance; closing them, even before the first is read, ends and
    reaps the espeak-ng process (a generator that never started would not run its cleanup)."""

    def __init__(self, synth: EspeakSynthesiser, proc: subprocess.Popen[bytes], leftover: bytes) -> None:
        self._synth, self._proc = synth, proc
        self._gen = synth._read(proc, leftover)
        self._started = False

    def __iter__(self) -> Iterator[np.ndarray]:
        return self

    def __next__(self) -> np.ndarray:
        self._started = True
        return next(self._gen)

    def close(self) -> None:
        if self._started:
            self._gen.close()
        else:
            self._synth._kill(self._proc)
            self._synth._reap(self._proc)


def _read_header(stream) -> tuple[int, bytes]:  # type: ignore[no-untyped-def]
    """Read a streamed WAV header up to the ``data`` chunk; returns (sample rate, bytes after it)."""
    buf = b""
    while len(buf) < 12:
        more = stream.read1(_READ)
        if not more:
            raise SpeechError("empty output")
        buf += more
    if buf[:4] != b"RIFF" or buf[8:12] != b"WAVE":
        raise SpeechError("output is not a WAV stream")
    pos = 12
    rate = channels = bits = None
    while True:
        while len(buf) < pos + 8:
            more = stream.read1(_READ)
            if not more:
                raise SpeechError("WAV header cut short")
            buf += more
        chunk_id, size = buf[pos:pos + 4], struct.unpack("<I", buf[pos + 4:pos + 8])[0]
        if chunk_id == b"data":
            break
        while len(buf) < pos + 8 + size:
            more = stream.read1(_READ)
            if not more:
                raise SpeechError("WAV header cut short")
            buf += more
        if chunk_id == b"fmt ":
            fmt, channels, rate, _, _, bits = struct.unpack("<HHIIHH", buf[pos + 8:pos + 24])
            if fmt != 1:
                raise SpeechError(f"WAV format {fmt} is not PCM")
        pos += 8 + size + (size & 1)
    if rate is None or channels != 1 or bits != 16:
        raise SpeechError(f"expected 16-bit mono PCM, got {channels} channel(s) of {bits} bits")
    return rate, buf[pos + 8:]
