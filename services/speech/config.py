"""Speech service configuration."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from common.config import Section, ServiceConfig
from common.game import DEFAULT_FACE_NAMES


class ErrorModelSettings(Section):
    """The simulated recogniser's error model (a new speaker every game).

    Each game draws, per recognition task, the speaker's recognition rate from a normal
    distribution clipped to [0.05, 0.99]. These numbers are our own estimates (the paper's
    Table 4 is lost); see docs/estimates.md.

    Attributes:
        rr_mean: Mean recognition rate per task (``help``, ``answer``, ``other``).
        rr_sd: Standard deviation of the recognition rate per task.
        reject_prob: Chance that an utterance finds no grammar path and is rejected.
        n_best: Hypotheses per utterance.
    """

    rr_mean: dict[str, float] = Field(default_factory=lambda: {"help": 0.82, "answer": 0.93, "other": 0.88})
    rr_sd: dict[str, float] = Field(default_factory=lambda: {"help": 0.08, "answer": 0.04, "other": 0.06})
    reject_prob: float = Field(default=0.04, ge=0.0, le=1.0)
    n_best: int = Field(default=3, ge=1, le=10)


class EndpointingSettings(Section):
    """Voice-activity detection and endpointing (seconds of audio); see services/speech/streaming.py.

    Attributes:
        vad_mode: VAD aggressiveness, 0 (loose) to 3 (strict).
        start_window_s: Window deciding that speech started.
        start_ratio: Share of it that must be speech.
        end_window_s: Window of the fallback end rule.
        end_ratio: Share of it that must be non-speech.
        early_end_s: Non-speech after a complete, non-extensible sentence that ends it.
        max_speech_s: Longer speech is cut and rejected.
    """

    vad_mode: int = Field(default=3, ge=0, le=3)
    start_window_s: float = Field(default=0.21, ge=0.03, le=1.0)
    start_ratio: float = Field(default=0.7, gt=0.0, le=1.0)
    end_window_s: float = Field(default=0.3, ge=0.06, le=2.0)
    end_ratio: float = Field(default=0.9, gt=0.0, le=1.0)
    early_end_s: float = Field(default=0.15, ge=0.03, le=2.0)
    max_speech_s: float = Field(default=8.0, gt=0.5, le=60.0)


class MicrophoneSettings(Section):
    """Capture from a sound card through PortAudio (``sounddevice``; Debian ``libportaudio2``).

    Attributes:
        device: Input device by index or by (part of its) name; None for the system default.
            ``python -m sounddevice`` lists them.
        samplerate: Capture rate; None tries 16 kHz, then the device's default rate
            (resampled to 16 kHz).
        channels: Channels captured.
        use_channels: Which captured channels (0-based) are averaged into the mono signal the
            recogniser hears; None: all of them. A ReSpeaker 4-Mic Array opened with 6 channels
            gives its processed (beamformed) signal on channel 0, the four raw microphones on
            1-4 and the loudspeaker's playback reference on 5, which must not be mixed in
            (``use_channels: [0]``).
        block_s: Audio per callback.
    """

    device: int | str | None = None
    samplerate: int | None = Field(default=None, ge=8000, le=192000)
    channels: int = Field(default=1, ge=1, le=8)
    use_channels: list[int] | None = Field(default=None, min_length=1, max_length=8)
    block_s: float = Field(default=0.03, ge=0.01, le=0.5)

    @model_validator(mode="after")
    def _channels_exist(self) -> MicrophoneSettings:
        bad = [c for c in self.use_channels or [] if not 0 <= c < self.channels]
        if bad:
            raise ValueError(f"use_channels {bad} not among the {self.channels} captured channel(s) "
                             f"(0-{self.channels - 1})")
        return self


class WavSettings(Section):
    """Play WAV files into the recogniser as if spoken into a microphone, one after another.

    Attributes:
        files: The files (any PCM WAV: resampled and mixed down as needed).
        gap_s: World seconds of silence between files.
        start_after_s: World seconds between the service's start and the first file, so that
            listeners connecting at start-up hear the first result.
    """

    files: list[Path] = Field(default_factory=list)
    gap_s: float = Field(default=1.0, ge=0.0)
    start_after_s: float = Field(default=2.0, ge=0.0)


class SimAudioSettings(Section):
    """The simulated person's voice: what they say, synthesised and mixed with noise.

    Attributes:
        voices: espeak-ng voices as ``name/wpm/pitch``; each game draws one (a new speaker).
        noise: ``white`` or ``babble``.
        snr_db: Signal-to-noise ratio over the speech.
        lead_s: Noise before the speech (world seconds).
        tail_s: Noise after it (longer than the endpointing window).
        robot_echo_db: The robot's own speech as the microphone hears it, in dB relative to the
            person's (loudspeakers sit closer to the microphone than the person: 0 to +6 is
            typical); None (the default): the simulated microphone does not hear the robot.
        robot_voice: The espeak-ng voice of that echo, as ``name/wpm/pitch``.
        cache_dir: Where synthesised speech is cached (default ``~/.cache/brian``).
    """

    voices: list[str] = Field(default_factory=lambda: ["en-us/160/50", "en-gb+f3/140/65", "en-us+m3/195/40",
                                                        "en-gb-x-rp+grandma/135/60", "en-us+grandpa/145/35"])
    noise: Literal["white", "babble"] = "white"
    snr_db: float = Field(default=30.0, ge=-10.0, le=80.0)
    lead_s: float = Field(default=0.4, ge=0.1, le=5.0)
    tail_s: float = Field(default=0.8, ge=0.4, le=5.0)
    robot_echo_db: float | None = Field(default=None, ge=-40.0, le=20.0)
    robot_voice: str = "en-us/175/50"
    cache_dir: Path | None = None

    @field_validator("robot_voice")
    @classmethod
    def _robot_voice_parses(cls, v: str) -> str:
        from services.speech.tts import Voice

        Voice.parse(v)
        return v

    @field_validator("voices")
    @classmethod
    def _voices_parse(cls, v: list[str]) -> list[str]:
        from services.speech.tts import Voice

        if not v:
            raise ValueError("at least one voice")
        for spec in v:
            Voice.parse(spec)
        return v


class OwnVoiceSettings(Section):
    """Ignoring what the microphone hears of the robot's own voice (services/speech/own_voice.py).

    Attributes:
        ignore: ``auto`` (the default): when the source can hear the robot (a microphone; the
            ``sim`` source with ``robot_echo_db`` set); ``always``; ``never``.
        tail_s: Echo after the robot's last sample that still counts as its voice: world seconds
            for simulated audio, wall seconds for a microphone (a real room echoes at 1x).
        max_overlap: An utterance more than this share of which fell while the robot was
            speaking is dropped (counted ``own_voice_ignored``) rather than published.
    """

    ignore: Literal["auto", "always", "never"] = "auto"
    tail_s: float = Field(default=0.3, ge=0.0, le=5.0)
    max_overlap: float = Field(default=0.5, ge=0.0, le=1.0)


class SpeechSettings(Section):
    """How speech is recognised.

    Attributes:
        recognizer: Recogniser backend: ``pocketsphinx`` (grammar recognition on audio) or
            ``sim`` (the error-model recogniser fed by the world's meanings, no audio).
        source: Audio source of ``pocketsphinx``: ``sim`` (the simulated person's synthesised
            speech), ``microphone`` or ``wav``.
        words_per_s: ``sim`` recogniser: speaking rate, to place the end of an utterance in time.
        processing_s: ``sim`` recogniser: recognition time after the end of speech.
        error_model: ``sim`` recogniser: its error model.
        confidence: Which confidence fills ``Hypothesis.confidence``: ``nbest`` (the N-best
            mass of the meaning), ``calibrated`` (a fitted probability that the meaning is
            right) or ``word_mean`` (the paper's mean per-word posterior). ``nbest`` is the
            default because with deliberation's clarifier (confirm below 0.6) it acted on a
            wrong request 2.7 % of the time against 17 % for ``calibrated`` (docs/speech.md);
            the calibrated one still decides rejection (``reject_below``).
        reject_below: Reject a result whose calibrated confidence is below this (out-of-grammar
            speech mostly).
        n_best: Hypotheses (distinct meanings) per utterance at most.
        deck: Card names of the deck in play (the grammar's card slot).
        pronunciations: Extra dictionary words, ``{"word": "W ER D"}`` (CMU phones).
        floor_dbfs: A white noise floor added to all input (pocketsphinx misbehaves on digital
            silence); None for none.
        calibration: The calibration file (default: the one shipped next to the code).
        decoder: pocketsphinx options. The beams are wider than pocketsphinx's defaults
            (1e-48, 1e-48, 7e-29): on the training corpus that stopped short answers from
            finding no path at all and raised out-of-grammar rejection, for 1.5x the CPU.
        endpointing: VAD and endpointing.
        microphone: The ``microphone`` source.
        wav: The ``wav`` source.
        sim_audio: The ``sim`` source.
        own_voice: Ignoring the robot's own voice (``pocketsphinx``).
    """

    recognizer: str = "sim"
    source: str = "sim"
    words_per_s: float = Field(default=2.5, gt=0.0)
    processing_s: float = Field(default=0.15, ge=0.0)
    error_model: ErrorModelSettings = Field(default_factory=ErrorModelSettings)
    confidence: Literal["calibrated", "nbest", "word_mean"] = "nbest"
    reject_below: float = Field(default=0.2, ge=0.0, le=1.0)
    n_best: int = Field(default=3, ge=1, le=10)
    deck: list[str] = Field(default_factory=lambda: list(DEFAULT_FACE_NAMES), min_length=1)
    pronunciations: dict[str, str] = Field(default_factory=dict)
    floor_dbfs: float | None = Field(default=-60.0, le=-20.0)
    calibration: Path | None = None
    decoder: dict[str, float | int | str | bool] = Field(
        default_factory=lambda: {"beam": 1e-60, "pbeam": 1e-60, "wbeam": 1e-40})
    endpointing: EndpointingSettings = Field(default_factory=EndpointingSettings)
    microphone: MicrophoneSettings = Field(default_factory=MicrophoneSettings)
    wav: WavSettings = Field(default_factory=WavSettings)
    sim_audio: SimAudioSettings = Field(default_factory=SimAudioSettings)
    own_voice: OwnVoiceSettings = Field(default_factory=OwnVoiceSettings)


class SpeechConfig(ServiceConfig):
    """Config of the speech service."""

    speech: SpeechSettings = Field(default_factory=SpeechSettings)
