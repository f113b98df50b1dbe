"""The ``microphone`` source (sources/microphone.py): device choice, capture, resampling, retries.

A fake ``sounddevice`` module drives the logic; a real device is exercised only when this
machine has one.
"""

from __future__ import annotations

import time

import numpy as np
import pytest

from common.clock import WorldClock
from common.config import ConfigError
from services.speech.audio import RATE
from services.speech.config import MicrophoneSettings, SpeechSettings
from services.speech.sources.base import Chunk
from services.speech.sources.microphone import MicrophoneSource, find_device, load_sounddevice


class FakeInputStream:
    def __init__(self, sd: FakeSoundDevice, device: int, samplerate: int, channels: int, dtype: str,
                 blocksize: int, callback) -> None:  # noqa: ANN001
        if samplerate not in sd.rates:
            raise RuntimeError(f"Invalid sample rate {samplerate}")
        self.sd, self.samplerate, self.channels, self.blocksize, self.callback = sd, samplerate, channels, blocksize, callback
        self.started = self.closed = False
        sd.opened.append(self)

    def start(self) -> None:
        self.started = True

    def stop(self) -> None:
        pass

    def close(self) -> None:
        self.closed = True

    def push(self, seconds: float, hz: float = 300.0) -> None:
        n = int(seconds * self.samplerate)
        t = np.arange(n) / self.samplerate
        x = (0.3 * np.sin(2 * np.pi * hz * t)).astype(np.float32)
        for i in range(0, n, self.blocksize):
            block = np.repeat(x[i:i + self.blocksize, None], self.channels, axis=1)
            self.callback(block, len(block), None, None)


class FakeSoundDevice:
    """Two input devices and one output-only device."""

    def __init__(self, rates: tuple[int, ...] = (16000, 48000), devices: list | None = None) -> None:
        self.rates = rates
        self._devices = devices if devices is not None else [
            {"name": "HDA Intel PCH: ALC3246 Analog (hw:0,0)", "max_input_channels": 2, "default_samplerate": 48000.0},
            {"name": "HDMI 0", "max_input_channels": 0, "default_samplerate": 48000.0},
            {"name": "ReSpeaker 4 Mic Array (UAC1.0)", "max_input_channels": 6, "default_samplerate": 48000.0},
        ]
        self.default = type("Default", (), {"device": [0, 1]})()
        self.opened: list[FakeInputStream] = []

    def query_devices(self, index: int | None = None):  # noqa: ANN201
        return self._devices if index is None else self._devices[index]

    def InputStream(self, **kw) -> FakeInputStream:  # noqa: N802 - sounddevice's name
        return FakeInputStream(self, **kw)


class Host:
    """Collects chunks."""

    def __init__(self) -> None:
        self.clock = WorldClock(20.0)
        self.chunks: list[Chunk] = []

    def submit(self, chunk: Chunk) -> None:
        self.chunks.append(chunk)


def settings(**mic) -> SpeechSettings:
    return SpeechSettings(recognizer="pocketsphinx", source="microphone", microphone=MicrophoneSettings(**mic))


def test_devices_are_found_by_index_or_by_part_of_their_name() -> None:
    sd = FakeSoundDevice()
    assert find_device(sd, None) == (0, "HDA Intel PCH: ALC3246 Analog (hw:0,0)")
    assert find_device(sd, 2)[1].startswith("ReSpeaker")
    assert find_device(sd, "respeaker")[0] == 2
    assert find_device(sd, "2")[0] == 2
    with pytest.raises(ConfigError, match="no input device matching 'HDMI'.*0: HDA.*2: ReSpeaker"):
        find_device(sd, "HDMI")
    with pytest.raises(ConfigError, match="no audio input device"):
        find_device(FakeSoundDevice(devices=[]), None)


def test_capture_at_16_khz_is_queued_as_real_time_mono_chunks() -> None:
    sd, host = FakeSoundDevice(), Host()
    src = MicrophoneSource(host, settings(device="ReSpeaker"), sd=sd)
    src.start()
    stream = sd.opened[0]
    assert (stream.samplerate, stream.started, stream.blocksize) == (16000, True, 480)
    stream.push(0.3)
    src.close()
    assert stream.closed
    audio = [c for c in host.chunks if c.samples is not None]
    assert sum(len(c.samples) for c in audio) == pytest.approx(0.3 * RATE, abs=480)
    assert all(c.samples.ndim == 1 and c.stream.scale == 1.0 for c in audio)
    assert host.chunks[-1].end and host.chunks[-1].samples is None
    assert "ReSpeaker" in src.notes()[0]


def test_a_device_that_refuses_16_khz_is_captured_at_its_rate_and_resampled() -> None:
    sd, host = FakeSoundDevice(rates=(48000,)), Host()
    src = MicrophoneSource(host, settings(), sd=sd)
    src.start()
    assert sd.opened[0].samplerate == 48000
    sd.opened[0].push(1.0, hz=300)
    src.close()
    x = np.concatenate([c.samples for c in host.chunks if c.samples is not None])
    assert len(x) == pytest.approx(RATE, abs=64)
    spectrum = np.abs(np.fft.rfft(x[1000:]))
    assert np.fft.rfftfreq(len(x) - 1000, 1 / RATE)[np.argmax(spectrum)] == pytest.approx(300, abs=3)


def test_a_missing_device_is_reported_and_retried_not_fatal() -> None:
    sd, host = FakeSoundDevice(devices=[]), Host()
    src = MicrophoneSource(host, settings(), sd=sd)
    src.start()
    try:
        assert "no audio input device" in src.notes()[0] and "retrying" in src.notes()[0]
    finally:
        src.close()
    assert host.chunks == []


def _real_input_device() -> str | None:
    try:
        sd = load_sounddevice()
        return None if not any(d.get("max_input_channels", 0) > 0 for d in sd.query_devices()) else "yes"
    except (ConfigError, Exception):  # noqa: BLE001 - PortAudio missing or failing: no device
        return None


@pytest.mark.skipif(_real_input_device() is None, reason="no audio input device on this machine (sounddevice lists none)")
def test_a_real_microphone_delivers_audio() -> None:
    host = Host()
    src = MicrophoneSource(host, settings())
    src.start()
    deadline = time.monotonic() + 5.0
    while not any(c.samples is not None for c in host.chunks) and time.monotonic() < deadline:
        time.sleep(0.05)  # waiting on real hardware, bounded
    src.close()
    assert any(c.samples is not None and len(c.samples) > 0 for c in host.chunks), src.notes()


def test_a_microphone_hears_the_robot_so_the_own_voice_gate_is_on_by_default() -> None:
    assert MicrophoneSource(Host(), settings(), sd=FakeSoundDevice()).hears_robot
