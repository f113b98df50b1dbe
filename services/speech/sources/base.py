"""What an audio source is given (:class:`AudioHost`) and what it provides (:class:`AudioSource`).

A source turns a device, files or the simulated world into :class:`Chunk` values handed to
:meth:`AudioHost.submit`, from any thread. Each chunk belongs to a :class:`Stream` that says how
its audio maps to wall-clock time: a microphone's audio is real time, the simulated person's is
world time (``scale`` = the time scale), so a result is published when a real-time recogniser
would have had it.
"""

from __future__ import annotations

import itertools
from collections.abc import Callable
from dataclasses import dataclass, field
from typing import TYPE_CHECKING, Any, ClassVar, Protocol

import numpy as np

from common.clock import WorldClock

if TYPE_CHECKING:
    from common.messages.base import Envelope, Message
    from common.topics import Topic
    from services.speech.config import SpeechSettings

_ids = itertools.count(1)


@dataclass(frozen=True)
class Stream:
    """A continuous piece of audio and its place in time.

    Parameters:
        id: Unique per stream.
        origin_wall_ns: Wall-clock time of its first sample.
        scale: Audio seconds per wall second (1 for a microphone, the time scale for the world).
        channel: The acoustic channel (a room, a microphone): streams of the same channel, one
            after another, let the recogniser keep what it learnt of the channel (its cepstral
            mean). Empty: a channel of its own.
        meta: What the source knows about it (the simulated person's true intent, a file name).
    """

    id: int
    origin_wall_ns: int
    scale: float = 1.0
    channel: str = ""
    meta: dict[str, Any] = field(default_factory=dict)

    @classmethod
    def new(cls, origin_wall_ns: int, scale: float = 1.0, channel: str = "", **meta: Any) -> Stream:
        """A stream with a fresh id."""
        return cls(next(_ids), origin_wall_ns, scale, channel, meta)

    def wall_ns(self, audio_s: float) -> int:
        """Wall time of stream second ``audio_s``."""
        return self.origin_wall_ns + int(audio_s / self.scale * 1e9)


@dataclass(frozen=True)
class Chunk:
    """Audio for the recogniser.

    Parameters:
        stream: Its stream.
        samples: 16 kHz mono float samples, or a function making them on the recogniser's
            thread (synthesis, file reading), which may raise ``AudioError`` or
            ``SynthesisError``.
        end: The stream ends after this chunk.
    """

    stream: Stream
    samples: np.ndarray | Callable[[], np.ndarray] | None
    end: bool = False


class AudioHost(Protocol):
    """The recogniser as its source sees it."""

    clock: WorldClock

    def submit(self, chunk: Chunk) -> None:
        """Queue audio for recognition (any thread)."""

    def call_soon_threadsafe(self, fn: Callable[[], None]) -> None:
        """Run ``fn`` on the service loop (any thread)."""

    def add_handler(self, topic: Topic, fn: Callable[[Message, Envelope], None]) -> None:
        """Subscribe to a bus topic (before the service starts)."""

    def source_error(self, code: str, detail: str) -> None:
        """Count and log audio that could not be used (loop thread)."""

    def set_deck(self, names: list[str]) -> None:
        """Switch the grammar's card names (loop thread)."""


class AudioSource:
    """Base of every audio source backend.

    Subclasses set :attr:`name`, check their settings in ``__init__`` without opening a device,
    open it in :meth:`start` and release it in :meth:`close`.

    Args:
        host: The recogniser.
        settings: The speech section of the config.
        seed: Seed for the source's random choices.
    """

    name: ClassVar[str] = ""

    def __init__(self, host: AudioHost, settings: SpeechSettings, seed: int = 0) -> None:
        self.host = host
        self.settings = settings
        self.seed = seed

    @property
    def hears_robot(self) -> bool:
        """Whether this source's audio can contain the robot's own voice (a room microphone)."""
        return False

    @property
    def real_time(self) -> bool:
        """Whether its audio runs at wall-clock speed whatever the time scale (a microphone in a
        real room, whose echo lasts its own time); simulated audio runs in world time."""
        return False

    def start(self) -> None:
        """Begin delivering audio."""

    def close(self) -> None:
        """Stop; no more chunks after this returns."""

    def notes(self) -> list[str]:
        """Remarks for the service status."""
        return []
