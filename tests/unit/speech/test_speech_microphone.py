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
                 blocksize: int, callback, finished_callback=None) -> None:  # noqa: ANN001
        if samplerate not in sd.rates:
            raise RuntimeError(f"Invalid sample rate {samplerate}")
        self.sd, self.samplerate, self.channels, self.blocksize, self.callback = sd, samplerate, channels, blocksize, callback
        self.finished_callback = finished_callback
        self.started = self.closed = False
        sd.opened.append(self)

    @property
    def active(self) -> bool:  # sounddevice's Stream.active
        return self.started and not self.closed

    def start(self) -> None:
        if self.sd.start_fails:
            self.sd.start_fails -= 1
            raise RuntimeError("Device unavailable [PaErrorCode -9985]")
        self.started = True

    def stop(self) -> None:
        self.started = False

    def close(self) -> None:
        self.closed = True

    def unplug(self) -> None:
        """What PortAudio does when the device goes: the stream ends, the finished callback runs."""
        self.started = False
        if self.finished_callback is not None:
            self.finished_callback()

    def push(self, seconds: float, hz: float = 300.0, clock_rate: float = 1.0, status: object = None) -> None:
        """``seconds`` of a tone, block by block, the wall clock moving with it (``clock_rate``
        wall seconds per audio second: not 1 for a card whose clock drifts); ``status`` goes with
        the first block (PortAudio's flags for what happened just before it)."""
        n = int(seconds * self.samplerate)
        t = np.arange(n) / self.samplerate
        x = (0.3 * np.sin(2 * np.pi * hz * t)).astype(np.float32)
        for i in range(0, n, self.blocksize):
            self.send(np.repeat(x[i:i + self.blocksize, None], self.channels, axis=1), clock_rate,
                      status if i == 0 else None)

    def send(self, block: np.ndarray, clock_rate: float = 1.0, status: object = None) -> None:
        """One block, as PortAudio hands it over once it has been recorded (the clock moves on)."""
        self.sd.now_ns += int(len(block) / self.samplerate * clock_rate * 1e9)
        self.callback(block, len(block), None, status)


class Status:
    """sounddevice's CallbackFlags, as far as an input stream sees them."""

    def __init__(self, input_overflow: bool = False) -> None:
        self.input_overflow = input_overflow

    def __bool__(self) -> bool:
        return self.input_overflow


class FakeSoundDevice:
    """Two input devices and one output-only device, and a wall clock (``now_ns``).

    ``_devices`` is what is plugged in; like PortAudio, :meth:`query_devices` lists what was
    plugged in when it was last initialised (:meth:`_initialize`).
    """

    def __init__(self, rates: tuple[int, ...] = (16000, 48000), devices: list | None = None) -> None:
        self.rates = rates
        self._devices = devices if devices is not None else [
            {"name": "HDA Intel PCH: ALC3246 Analog (hw:0,0)", "max_input_channels": 2, "default_samplerate": 48000.0},
            {"name": "HDMI 0", "max_input_channels": 0, "default_samplerate": 48000.0},
            {"name": "ReSpeaker 4 Mic Array (UAC1.0)", "max_input_channels": 6, "default_samplerate": 48000.0},
        ]
        self.default = type("Default", (), {"device": [0, 1]})()
        self.opened: list[FakeInputStream] = []
        self.start_fails = 0
        self.now_ns = 1_800_000_000_000_000_000
        self.inits = 0
        self._initialize()

    def wall_ns(self) -> int:
        return self.now_ns

    def _terminate(self) -> None:
        self._listed = None

    def _initialize(self) -> None:
        self._listed, self.inits = list(self._devices), self.inits + 1

    def query_devices(self, index: int | None = None):  # noqa: ANN201
        assert self._listed is not None, "PortAudio not initialised"
        return self._listed if index is None else self._listed[index]

    def InputStream(self, **kw) -> FakeInputStream:  # noqa: N802 - sounddevice's name
        return FakeInputStream(self, **kw)


class Host:
    """Collects chunks."""

    def __init__(self) -> None:
        self.clock = WorldClock(20.0)
        self.chunks: list[Chunk] = []

    def submit(self, chunk: Chunk) -> None:
        self.chunks.append(chunk)


class Timers:
    """Timers run by hand, and a clock moved by hand: no sleeps, no threads."""

    def __init__(self) -> None:
        self.pending: list[tuple[float, object]] = []
        self.now = 100.0

    def __call__(self, delay: float, fn):  # noqa: ANN001, ANN204
        timers = self

        class _T:
            def start(self) -> None:
                timers.pending.append((delay, self))

            def cancel(self) -> None:
                timers.pending = [(d, t) for d, t in timers.pending if t is not self]

            def run(self) -> None:
                fn()

        return _T()

    def monotonic(self) -> float:
        return self.now

    def delays(self) -> list[float]:
        return [d for d, _ in self.pending]

    def run(self, delay: float) -> None:
        """Run the (first) pending timer of this delay."""
        for d, t in self.pending:
            if d == delay:
                self.pending.remove((d, t))
                t.run()
                return
        raise AssertionError(f"no timer of {delay} s pending: {self.delays()}")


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
    src = MicrophoneSource(host, settings(device="ReSpeaker"), sd=sd, wall_ns=sd.wall_ns)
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
    src = MicrophoneSource(host, settings(), sd=sd, wall_ns=sd.wall_ns)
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


def _source(sd: FakeSoundDevice, host: Host) -> tuple[MicrophoneSource, Timers]:
    from services.speech.sources import microphone as m

    timers = Timers()
    src = MicrophoneSource(host, settings(), sd=sd, timer=timers, monotonic=timers.monotonic, wall_ns=sd.wall_ns)
    assert (m.RETRY_S, m.WATCH_S, m.STALL_S) == (5.0, 1.0, 2.0)
    return src, timers


def test_a_microphone_unplugged_during_capture_is_reported_closed_and_retried() -> None:
    sd, host = FakeSoundDevice(), Host()
    src, timers = _source(sd, host)
    src.start()
    first = sd.opened[0]
    first.push(0.3)
    timers.run(1.0)  # the watchdog: blocks arrive, all is well
    assert src.problem is None and timers.delays() == [1.0]
    devices, sd._devices = sd._devices, []
    first.unplug()  # PortAudio ends the stream: the finished callback asks for a check now
    timers.run(0.0)
    assert first.closed and "stream stopped" in src.notes()[0] and "retrying every 5 s" in src.notes()[0]
    assert host.chunks[-1].end and host.chunks[-1].stream is host.chunks[0].stream
    assert timers.delays() == [5.0]
    timers.run(5.0)  # still unplugged: the retry says so and retries again
    assert "no audio input device" in src.notes()[0] and len(sd.opened) == 1 and timers.delays() == [5.0]
    sd._devices = devices  # plugged in again
    timers.run(5.0)
    second = sd.opened[-1]
    assert second is not first and second.started and src.problem is None
    second.push(0.1)
    new = [c for c in host.chunks if c.samples is not None and c.stream is not host.chunks[0].stream]
    assert new and "lost 1 times" in src.notes()[0]
    src.close()
    assert second.closed and timers.pending == []


def test_a_stream_that_stops_calling_back_is_noticed_by_the_watchdog() -> None:
    sd, host = FakeSoundDevice(), Host()
    src, timers = _source(sd, host)
    src.start()
    sd.opened[0].push(0.1)
    timers.now += 1.5
    timers.run(1.0)
    assert src.problem is None
    timers.now += 1.0  # 2.5 s without a block: PortAudio went quiet, the stream still "active"
    timers.run(1.0)
    assert sd.opened[0].closed and "no audio for 2.5 s" in src.notes()[0] and timers.delays() == [5.0]
    src.close()


def test_a_late_finish_of_a_closed_stream_does_not_touch_the_new_one() -> None:
    sd, host = FakeSoundDevice(), Host()
    src, timers = _source(sd, host)
    src.start()
    first = sd.opened[0]
    first.unplug()
    timers.run(0.0)
    timers.run(5.0)
    second = sd.opened[-1]
    first.unplug()  # the old stream's callback once more
    for d in list(timers.delays()):
        timers.run(d)
    assert not second.closed and src.problem is None
    src.close()


def test_a_stream_that_fails_to_start_is_closed_before_the_retry() -> None:
    sd, host = FakeSoundDevice(), Host()
    sd.start_fails = 1
    src, timers = _source(sd, host)
    src.start()
    assert sd.opened[0].closed and "Device unavailable" in src.notes()[0] and timers.delays() == [5.0]
    timers.run(5.0)
    assert len(sd.opened) == 2 and sd.opened[1].started and not sd.opened[1].closed and src.problem is None
    src.close()
    assert all(s.closed for s in sd.opened)


def test_a_microphone_plugged_in_after_the_start_is_found_on_a_retry() -> None:
    sd, host = FakeSoundDevice(devices=[]), Host()
    src, timers = _source(sd, host)
    src.start()
    assert "no audio input device" in src.notes()[0]
    sd._devices = [{"name": "USB PnP Sound Device", "max_input_channels": 1, "default_samplerate": 48000.0}]
    timers.run(5.0)  # PortAudio still lists what it saw at start unless it is asked again
    assert sd.opened and sd.opened[-1].started and src.problem is None
    assert "USB PnP" in src.notes()[0]
    src.close()


def _wall_s(chunk: Chunk, offset_samples: int = 0) -> float:
    return chunk.stream.wall_ns(offset_samples / RATE) / 1e9


def test_lost_audio_does_not_shift_what_comes_after_it() -> None:
    sd, host = FakeSoundDevice(), Host()
    src, timers = _source(sd, host)
    src.start()
    stream = sd.opened[0]
    stream.push(1.0)
    sd.now_ns += 500_000_000  # half a second of audio dropped by PortAudio...
    before = sd.now_ns
    stream.push(0.3, status=Status(input_overflow=True))  # ...and said with the next block
    first, *later = [c for c in host.chunks if c.samples is not None]
    after = [c for c in host.chunks if c.samples is not None and c.stream is not first.stream]
    assert after, "the audio after the gap is in a stream of its own"
    assert abs(_wall_s(after[0]) - before / 1e9) < 0.05  # stamped with when it was heard
    ends = [c for c in host.chunks if c.end]
    assert [c.stream for c in ends] == [first.stream]  # the stream before the gap is ended
    assert src.overflows == 1 and src.retimed == 1 and "re-timed 1 times" in src.notes()[0]
    assert after[0].stream.channel == first.stream.channel  # the same microphone: what the recogniser learnt of it is kept
    src.close()


def test_a_sound_card_whose_clock_drifts_is_re_timed_before_the_drift_matters() -> None:
    sd, host = FakeSoundDevice(), Host()
    src, timers = _source(sd, host)
    src.start()
    start = sd.now_ns
    sd.opened[0].push(300.0, clock_rate=1.001)  # 1,000 ppm: 0.3 s behind after 5 minutes
    audio = [c for c in host.chunks if c.samples is not None]
    last = audio[-1].stream
    said = sum(len(c.samples) for c in audio if c.stream is last)  # where the stream's audio ends
    assert abs(last.wall_ns(said / RATE) / 1e9 - sd.now_ns / 1e9) <= 0.1 + 1e-3
    assert src.retimed == 2  # at 0.1 s behind, at 100 s and at 200 s
    assert audio[0].stream.origin_wall_ns == start
    src.close()


def test_a_steady_card_is_never_re_timed() -> None:
    sd, host = FakeSoundDevice(), Host()
    src, timers = _source(sd, host)
    src.start()
    sd.opened[0].push(60.0)
    assert src.retimed == 0
    assert len({c.stream.id for c in host.chunks}) == 1
    src.close()


def test_only_the_chosen_channels_make_the_signal_so_a_playback_reference_is_left_out() -> None:
    sd, host = FakeSoundDevice(), Host()
    src = MicrophoneSource(host, settings(device="ReSpeaker", channels=6, use_channels=[0]), sd=sd,
                           wall_ns=sd.wall_ns)
    src.start()
    stream = sd.opened[0]
    block = np.zeros((stream.blocksize, 6), np.float32)
    block[:, 0] = 0.25  # the processed signal
    block[:, 5] = 1.0  # the robot's own voice, fed back as the playback reference
    stream.send(block)
    src.close()
    (chunk,) = [c for c in host.chunks if c.samples is not None]
    assert np.allclose(chunk.samples, 0.25)


def test_a_channel_that_is_not_captured_is_refused_with_the_ones_that_are() -> None:
    with pytest.raises(ValueError, match=r"use_channels \[6\] not among the 6 captured channel\(s\) \(0-5\)"):
        MicrophoneSettings(channels=6, use_channels=[0, 6])


def test_a_microphone_is_real_time_so_the_gate_keeps_the_rooms_echo_unscaled() -> None:
    from services.speech.sources.base import AudioSource

    assert MicrophoneSource(Host(), settings(), sd=FakeSoundDevice()).real_time
    assert AudioSource.real_time.fget(object.__new__(AudioSource)) is False  # simulated audio: world time


def test_the_notes_give_the_input_level_and_say_when_it_clips() -> None:
    sd, host = FakeSoundDevice(), Host()
    src, timers = _source(sd, host)
    src.start()
    stream = sd.opened[0]
    stream.push(1.0)  # a 0.3 tone: about -10 dBFS
    assert "peak -10 dBFS" in src.notes()[0] and len(src.notes()) == 1
    loud = np.ones((stream.blocksize, stream.channels), np.float32)  # at full scale: clipped
    for _ in range(10):
        stream.send(loud)
    assert any(n.startswith("microphone: clipping") and "lower the input gain" in n for n in src.notes())
    src.close()
