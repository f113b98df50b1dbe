"""Physio: heart rate at 2 Hz, its validity, the baseline and arousal. Heart rate is health data."""

from __future__ import annotations

from typing import Literal

from common.messages.base import Message, register
from common.messages.fields import Bpm, BpmDelta, Name, Text, TimeNs

ArousalLevel = Literal["high", "low", "unknown"]


@register
class HeartRate(Message):
    """One 2 Hz heart-rate sample with validity and arousal (sensor stream).

    ``bpm`` and ``baseline_bpm`` are pipeline outputs (accepted readings), so they lie in
    [0, 300]; an impossible raw reading never gets here, it makes the sample invalid with its
    reason.

    v1: initial. v2: ``baseline_bpm`` in [0, 300], ``delta_bpm`` in [-300, 300], ``reason`` at
    most 64 characters, ``t_ns`` never negative.
    """

    KIND = "physio.heart_rate"
    VERSION = 2

    t_ns: TimeNs
    bpm: Bpm | None = None
    valid: bool
    reason: Name | None = None
    baseline_bpm: Bpm | None = None
    arousal: ArousalLevel = "unknown"
    delta_bpm: BpmDelta | None = None


@register
class SensorState(Message):
    """A change of the heart-rate sensor's state: baseline ready, lost, recovered (reliable).

    v1: initial. v2: ``baseline_bpm`` in [0, 300], ``detail`` at most 2,000 characters,
    ``t_ns`` never negative.
    """

    KIND = "physio.sensor_state"
    VERSION = 2

    t_ns: TimeNs
    state: Literal["baseline_ready", "lost", "recovered"]
    baseline_bpm: Bpm | None = None
    detail: Text = ""
