"""The ``sim`` audio source: the simulated person's utterances, synthesised and mixed with noise.

Every ``say`` act of the world (``sim/acts``) is spoken with espeak-ng in this game's voice (a
new speaker per game, drawn from ``sim_audio.voices``), padded with noise and mixed at
``sim_audio.snr_db``. Its audio runs in world time: the stream starts ``lead_s`` before the act's
time, at the time scale's speed, so the result is published at the world time a real-time
recogniser would have it. Synthesis runs on the recogniser's thread, not the service loop.
All utterances share one acoustic channel (the simulated room), as a microphone's would.

With ``sim_audio.robot_echo_db`` set, the simulated microphone also hears the robot: every
behaviour actuation starts with speech (``actuation/actions``) is synthesised in
``sim_audio.robot_voice`` at its wall start time, that many dB relative to the person's speech,
in the same room noise; such streams carry ``robot=True`` in their meta.
"""

from __future__ import annotations

import random

import numpy as np

from common import topics
from common.messages.base import Envelope
from common.messages.actuation import ActionStatus
from common.messages.deliberation import GameEvent
from common.messages.sim import PersonAct, WorldBoard
from services.speech.noise import Babble, mix, pad, seeded, white
from services.speech.config import SpeechSettings
from services.speech.sources.base import AudioHost, AudioSource, Chunk, Stream
from services.speech.tts import Synthesiser, Voice, default_cache_dir


class SimPersonSource(AudioSource):
    """Speaks what the simulated person says."""

    name = "sim"

    def __init__(self, host: AudioHost, settings: SpeechSettings, seed: int = 0) -> None:
        """Args:
        host: The recogniser.
        settings: Speech settings (``sim_audio``).
        seed: Seed of the voice draws and the noise.
        """
        super().__init__(host, settings, seed)
        self.audio = settings.sim_audio
        self.synth = Synthesiser(self.audio.cache_dir or default_cache_dir())
        self.voices = [Voice.parse(v) for v in self.audio.voices]
        self._rng = random.Random(seed)
        self.voice = self.voices[0]
        self.games = 0
        self._said = 0
        self._deck: list[str] | None = None
        self._babble: Babble | None = None
        self.robot_voice = Voice.parse(self.audio.robot_voice)
        self.echoes = 0
        host.add_handler(topics.SIM_ACTS, self._on_act)
        host.add_handler(topics.DELIB_GAME, self._on_game)
        host.add_handler(topics.SIM_BOARD, self._on_board)
        if self.audio.robot_echo_db is not None:
            host.add_handler(topics.ACTUATION_ACTIONS, self._on_robot_action)

    @property
    def hears_robot(self) -> bool:
        """True when the simulated microphone hears the robot (``robot_echo_db`` set)."""
        return self.audio.robot_echo_db is not None

    def new_speaker(self) -> Voice:
        """Draw this game's voice."""
        self.voice = self._rng.choice(self.voices)
        return self.voice

    def _on_game(self, msg: GameEvent, env: Envelope) -> None:
        if msg.event == "started":
            self.games += 1
            self.new_speaker()

    def _on_board(self, msg: WorldBoard, env: Envelope) -> None:
        if msg.face_names != self._deck:
            self._deck = list(msg.face_names)
            self.host.set_deck(self._deck)

    def _on_act(self, act: PersonAct, env: Envelope) -> None:
        if act.act != "say" or not act.text.strip():
            return
        scale = self.host.clock.time_scale
        stream = Stream.new(act.t_ns - int(self.audio.lead_s / scale * 1e9), scale, "sim-room", intent=act.intent,
                            slots={k: str(v) for k, v in act.slots.items()}, text=act.text, voice=str(self.voice))
        n, voice, text = self._said, self.voice, act.text
        self._said += 1
        self.host.submit(Chunk(stream, lambda: self.render(text, voice, n), end=True))

    def _on_robot_action(self, msg: ActionStatus, env: Envelope) -> None:
        if msg.status != "started" or msg.audio_start_ns is None or not msg.utterance.strip():
            return
        scale = self.host.clock.time_scale
        stream = Stream.new(msg.audio_start_ns - int(self.audio.lead_s / scale * 1e9), scale, "sim-room",
                            robot=True, text=msg.utterance)
        n, text = self._said, msg.utterance
        self._said += 1
        self.echoes += 1
        gain = 10 ** ((self.audio.robot_echo_db or 0.0) / 20)
        self.host.submit(Chunk(stream, lambda: self.render(text, self.robot_voice, n, gain), end=True))

    def render(self, text: str, voice: Voice, n: int = 0, gain: float = 1.0) -> np.ndarray:
        """The audio of utterance number ``n``: speech (times ``gain``) in noise, padded (recogniser thread)."""
        speech = self.synth.speak(text, voice) * gain
        x = pad(speech, self.audio.lead_s, self.audio.tail_s)
        rng = seeded(self.seed, n)
        if self.audio.noise == "babble":
            if self._babble is None:
                self._babble = Babble(self.synth)
            noise = self._babble(len(x), rng)
        else:
            noise = white(len(x), rng)
        y = mix(x, noise, self.audio.snr_db + 20 * np.log10(gain))
        return y / max(1.0, float(np.max(np.abs(y))) / 0.99)

    def notes(self) -> list[str]:
        """The voice and noise in use."""
        return [f"sim audio: voice {self.voice}, {self.audio.noise} noise at {self.audio.snr_db:g} dB SNR, "
                f"{self._said} utterances said, synthesis cache {self.synth.hits} hits / {self.synth.misses} misses"]
