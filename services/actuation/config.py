"""Actuation service configuration: voice, robot driver, face, limits and safety."""

from __future__ import annotations

from pathlib import Path
from typing import Literal

from pydantic import Field, field_validator, model_validator

from common.config import Section, ServiceConfig

EMOTIONS = ("happy", "neutral", "sad")

DEFAULT_GESTURES: dict[str, float] = {
    "none": 0.0,
    "nod": 0.8,
    "wave": 2.5,
    "point": 1.4,
    "clap": 2.0,
    "open_arms": 1.2,
    "thumbs_up": 1.4,
    "shrug": 1.0,
    "lean_in": 1.0,
}


class Prosody(Section):
    """How the robot speaks in one emotion (espeak-ng units; piper maps rate and volume).

    Attributes:
        rate: Speaking rate in words per minute (espeak-ng ``-s``; 175 is its default).
        pitch: Base pitch, 0-99 (espeak-ng ``-p``; 50 is its default).
        volume: Amplitude, 0-200 (espeak-ng ``-a``; 100 is its default).
    """

    rate: int = Field(default=160, ge=40, le=600)
    pitch: int = Field(default=50, ge=0, le=99)
    volume: int = Field(default=100, ge=0, le=200)


def _default_prosody() -> dict[str, Prosody]:
    # Happy: a little faster and higher; sad: slower, lower and softer (the original robot varied
    # intonation with its emotion; these are our estimates, see docs/actuation.md).
    return {
        "happy": Prosody(rate=170, pitch=68, volume=110),
        "neutral": Prosody(rate=155, pitch=50, volume=100),
        "sad": Prosody(rate=130, pitch=32, volume=85),
    }


class VoiceLimits(Section):
    """Bounds every speech command is clipped to, whatever config or a command asks for.

    Attributes:
        min_rate: Slowest speaking rate (words per minute).
        max_rate: Fastest speaking rate; older adults follow slower speech better.
        max_volume: Loudest amplitude (espeak-ng units, 100 = its default loudness).
        max_speech_s: Longest utterance in seconds of audio; longer speech is cut here (it
            matches deliberation's default action watchdog, 30 world seconds).
        synth_timeout_s: Wall seconds the synthesiser may go without handing over audio,
            before the line has started, until the behaviour fails (a hung synthesiser must not
            hold the robot; a slow one still streaming is not cut off).
    """

    min_rate: int = Field(default=90, ge=40, le=600)
    max_rate: int = Field(default=200, ge=40, le=600)
    max_volume: int = Field(default=150, ge=0, le=200)
    max_speech_s: float = Field(default=30.0, gt=0.0, le=600.0)
    synth_timeout_s: float = Field(default=10.0, gt=0.0, le=300.0)

    @model_validator(mode="after")
    def _ordered(self) -> VoiceLimits:
        if self.min_rate > self.max_rate:
            raise ValueError("min_rate must not exceed max_rate")
        return self


class FaceSettings(Section):
    """The ``virtual`` driver's drawn face.

    Attributes:
        size: Width and height of a frame in pixels.
        fps: Frames per wall second while the robot speaks (the mouth moves with the audio).
        save: Which frames are also written as PNG files: ``keyframes`` (one when each behaviour
            starts, plus ``latest.png``), ``all``, or ``none``. Every frame is streamed on the bus.
        stream: Publish frames on ``actuation/face``.
    """

    size: int = Field(default=240, ge=64, le=1024)
    fps: float = Field(default=6.0, ge=0.0, le=30.0)
    save: Literal["keyframes", "all", "none"] = "keyframes"
    stream: bool = True


class JointLimit(Section):
    """Bounds of one joint of a physical robot.

    Attributes:
        min: Lowest position (degrees, or the joint's own unit).
        max: Highest position.
        max_speed: Fastest motion in units per second.
        rest: Position at rest (and after a halt).
    """

    min: float
    max: float
    max_speed: float = Field(gt=0.0)
    rest: float = 0.0

    @model_validator(mode="after")
    def _ordered(self) -> JointLimit:
        if self.min > self.max or not self.min <= self.rest <= self.max:
            raise ValueError("a joint needs min <= rest <= max")
        return self


def _default_joints() -> dict[str, JointLimit]:
    # An upper-body humanoid like Brian 2.0: head, two arms, expressive brows and mouth corners.
    j = JointLimit
    return {
        "head_pan": j(min=-60, max=60, max_speed=90),
        "head_tilt": j(min=-30, max=25, max_speed=60),  # down to the board's near row (-25)
        "left_shoulder": j(min=-30, max=150, max_speed=90),
        "left_elbow": j(min=0, max=120, max_speed=120),
        "right_shoulder": j(min=-30, max=150, max_speed=90),
        "right_elbow": j(min=0, max=120, max_speed=120),
        "torso_lean": j(min=-5, max=15, max_speed=20),
        "brows": j(min=-1, max=1, max_speed=4),
        "mouth_corners": j(min=-1, max=1, max_speed=4),
    }


Keyframe = dict[str, float]


def _default_poses() -> dict[str, list[Keyframe]]:
    # Keyframes: "t" in seconds from the gesture's start, other keys joint targets. Pointing is
    # computed from the cell, so "point" only raises the arm here. At the gestures' default
    # durations every step stays within 90 % of its joint's top speed from rest and ends at
    # rest, so a default gesture is never cut short (test_actuation_physical.py).
    return {
        "nod": [{"t": 0.2, "head_tilt": 10}, {"t": 0.5, "head_tilt": -4}, {"t": 0.8, "head_tilt": 0}],
        "wave": [{"t": 1.0, "right_shoulder": 80, "right_elbow": 40}, {"t": 1.25, "right_elbow": 65},
                 {"t": 1.5, "right_shoulder": 80, "right_elbow": 40},
                 {"t": 2.5, "right_shoulder": 0, "right_elbow": 0}],
        "point": [{"t": 0.5, "right_shoulder": 40, "right_elbow": 10}, {"t": 0.9, "right_shoulder": 40},
                  {"t": 1.4, "right_shoulder": 0, "right_elbow": 0}],
        "clap": [{"t": 0.6, "left_shoulder": 45, "right_shoulder": 45, "left_elbow": 60, "right_elbow": 60},
                 {"t": 0.8, "left_elbow": 80, "right_elbow": 80}, {"t": 1.0, "left_elbow": 60, "right_elbow": 60},
                 {"t": 1.2, "left_elbow": 80, "right_elbow": 80},
                 {"t": 2.0, "left_shoulder": 0, "right_shoulder": 0, "left_elbow": 0, "right_elbow": 0}],
        "open_arms": [{"t": 0.5, "left_shoulder": 40, "right_shoulder": 40},
                      {"t": 0.7, "left_shoulder": 40, "right_shoulder": 40},
                      {"t": 1.2, "left_shoulder": 0, "right_shoulder": 0}],
        "thumbs_up": [{"t": 0.4, "right_shoulder": 30, "right_elbow": 40},
                      {"t": 0.9, "right_shoulder": 30, "right_elbow": 40},
                      {"t": 1.4, "right_shoulder": 0, "right_elbow": 0}],
        "shrug": [{"t": 0.5, "left_shoulder": 20, "right_shoulder": 20, "head_tilt": 5},
                  {"t": 1.0, "left_shoulder": 0, "right_shoulder": 0, "head_tilt": 0}],
        "lean_in": [{"t": 0.5, "torso_lean": 6, "head_tilt": 8}, {"t": 0.6, "torso_lean": 6, "head_tilt": 8},
                    {"t": 1.0, "torso_lean": 0, "head_tilt": 0}],
    }


def _default_expressions() -> dict[str, Keyframe]:
    return {
        "happy": {"brows": 0.5, "mouth_corners": 0.8},
        "neutral": {"brows": 0.0, "mouth_corners": 0.0},
        "sad": {"brows": -0.6, "mouth_corners": -0.7},
    }


class PhysicalSettings(Section):
    """A physical robot's joints, gestures and expressions (drivers built on ``PhysicalDriver``).

    Attributes:
        joints: Every joint with its limits; any target outside them is clipped.
        poses: Gesture name to keyframes (``t`` plus joint targets).
        expressions: Emotion to joint targets of the face.
        board_pan_deg: Head/arm pan spanning the board's four columns, left to right.
        board_tilt_deg: Head tilt spanning the board's four rows, far to near.
        expression_s: When the face reaches the emotion's expression, from the behaviour's start
            (0.45 s lets the default face go from sad to happy within its top speed).
        look_s: When the head has turned to the cell being pointed at.
    """

    joints: dict[str, JointLimit] = Field(default_factory=_default_joints)
    poses: dict[str, list[Keyframe]] = Field(default_factory=_default_poses)
    expressions: dict[str, Keyframe] = Field(default_factory=_default_expressions)
    board_pan_deg: tuple[float, float] = (-30.0, 30.0)
    board_tilt_deg: tuple[float, float] = (-5.0, -25.0)
    expression_s: float = Field(default=0.45, gt=0.0, le=5.0)
    look_s: float = Field(default=0.5, gt=0.0, le=5.0)


class ActuationSettings(Section):
    """How the robot performs behaviours.

    Attributes:
        driver: Robot backend name: ``log``, ``virtual`` (a drawn face) or ``dryrun`` (the
            physical-robot interface with limits, sending to the log).
        tts: Speech synthesiser: ``espeak`` (espeak-ng, the default), ``piper`` (optional extra,
            GPL), or ``none`` (no audio; durations estimated from the words).
        audio: Where speech goes: ``auto`` (the sound device when there is one, else WAV
            files), ``device``, ``wav`` or ``none`` (synthesised and timed, then discarded).
        output_dir: Where WAV files and face frames go (one folder per run); default
            ``<common.data_dir>/actuation``.
        keep_runs: How many run folders to keep in ``output_dir`` (older ones are removed).
        espeak_voice: espeak-ng voice name (``espeak-ng --voices=en``).
        piper_model: The piper ``.onnx`` voice; default: the one in an installed voice package.
        prosody: Rate, pitch and volume per robot emotion.
        limits: Bounds every speech command is clipped to.
        words_per_s: Speaking rate used to time an utterance when nothing is synthesised.
        pause_s: Fixed time added to every such estimated utterance (breath, turn-taking).
        gestures: Known gestures and how long each takes in seconds; others are rejected
            (``none``, no gesture, is always known).
        max_gesture_s: Longest a gesture may take; longer ones are clipped.
        max_utterance_chars: Longer utterances are rejected.
        max_utterance_words: Utterances with more words are rejected.
        max_queue: Commands waiting beyond this are rejected rather than delayed without bound.
        print_transcript: Write each performed behaviour to standard output (the ``log`` driver).
        pause_line: What the robot says, once, when deliberation disappears mid-game.
        face: The ``virtual`` driver's face.
        physical: Joints, limits and gestures of a physical robot.
    """

    driver: str = "log"
    tts: str = "espeak"
    audio: Literal["auto", "device", "wav", "none"] = "auto"
    output_dir: Path | None = None
    keep_runs: int = Field(default=10, ge=1, le=1000)
    espeak_voice: str = Field(default="en-us", pattern=r"^[A-Za-z0-9_+\-]{1,40}$")
    piper_model: Path | None = None
    prosody: dict[str, Prosody] = Field(default_factory=_default_prosody)
    limits: VoiceLimits = Field(default_factory=VoiceLimits)
    words_per_s: float = Field(default=2.5, gt=0.0, le=10.0)
    pause_s: float = Field(default=0.4, ge=0.0, le=5.0)
    gestures: dict[str, float] = Field(default_factory=lambda: dict(DEFAULT_GESTURES))
    max_gesture_s: float = Field(default=5.0, gt=0.0, le=60.0)
    max_utterance_chars: int = Field(default=600, ge=1, le=600)
    max_utterance_words: int = Field(default=60, ge=1, le=600)
    max_queue: int = Field(default=8, ge=1, le=100)
    print_transcript: bool = True
    pause_line: str = Field(default="Let's take a short break. I will wait here with you.", min_length=1,
                            max_length=200)
    face: FaceSettings = Field(default_factory=FaceSettings)
    physical: PhysicalSettings = Field(default_factory=PhysicalSettings)

    @field_validator("prosody")
    @classmethod
    def _every_emotion(cls, v: dict[str, Prosody]) -> dict[str, Prosody]:
        missing = [e for e in EMOTIONS if e not in v]
        if missing:
            raise ValueError(f"prosody needs every emotion; missing {missing}")
        return v

    @field_validator("gestures")
    @classmethod
    def _gesture_times(cls, v: dict[str, float]) -> dict[str, float]:
        bad = [g for g, s in v.items() if not 0.0 <= s < 600.0]
        if bad:
            raise ValueError(f"gesture durations must be within [0, 600) s: {bad}")
        return v


class ActuationConfig(ServiceConfig):
    """Config of the actuation service."""

    actuation: ActuationSettings = Field(default_factory=ActuationSettings)
