"""Audio outputs and run folders: the device sink's buffering, auto selection, tidy run folders."""

from __future__ import annotations

import sys
import types

import numpy as np
import pytest

from services.actuation.config import ActuationSettings
from services.actuation.speech.device import DeviceSink


class FakeStream:
    """Stands in for ``sounddevice.OutputStream``: the test pulls blocks like PortAudio would."""

    def __init__(self, samplerate: int, channels: int, dtype: str, callback) -> None:
        self.samplerate, self.callback, self.started, self.closed = samplerate, callback, False, False

    def start(self) -> None:
        self.started = True

    def stop(self) -> None:
        self.started = False

    def close(self) -> None:
        self.closed = True

    def pull(self, frames: int) -> np.ndarray:
        out = np.full((frames, 1), 7, np.int16)
        self.callback(out, frames, None, None)
        return out[:, 0].copy()


def test_the_device_sink_plays_queued_samples_in_order_and_pads_with_silence(tmp_path) -> None:
    streams: list[FakeStream] = []
    sink = DeviceSink(ActuationSettings(), tmp_path, stream_factory=lambda **kw: streams.append(FakeStream(**kw)) or streams[-1])
    sink.begin("a", 22050)
    sink.write(np.arange(1, 6, dtype=np.int16))
    sink.write(np.arange(6, 9, dtype=np.int16))
    assert streams[0].started and streams[0].samplerate == 22050
    assert streams[0].pull(4).tolist() == [1, 2, 3, 4]
    assert streams[0].pull(6).tolist() == [5, 6, 7, 8, 0, 0]
    sink.write(np.arange(10, 20, dtype=np.int16))
    sink.halt()
    assert streams[0].pull(3).tolist() == [0, 0, 0]
    sink.begin("b", 22050)
    assert len(streams) == 1  # same rate: the stream stays open
    sink.begin("c", 16000)
    assert streams[0].closed and streams[1].samplerate == 16000
    sink.close()
    assert streams[1].closed


@pytest.mark.parametrize("device", ["Fake Speaker", None])
def test_auto_audio_uses_the_device_when_there_is_one_else_wav_files(rig_factory, monkeypatch, device) -> None:
    # Both answers of output_device() are made here, so both branches are tested on any machine.
    monkeypatch.setattr("services.actuation.service.output_device", lambda: device)
    monkeypatch.setattr("services.actuation.speech.device.output_device", lambda: device)
    monkeypatch.setitem(sys.modules, "sounddevice", types.SimpleNamespace(OutputStream=FakeStream))
    rig = rig_factory(audio="auto")
    notes = rig.svc.status_notes()
    if device is None:
        assert rig.svc.backends()["audio"] == "wav"
        assert any("no sound device: WAV files" in n for n in notes)
    else:
        assert rig.svc.backends()["audio"] == "device"
        assert any("the sound device (sound device Fake Speaker)" in n for n in notes), notes


def test_old_run_folders_are_pruned_and_nothing_else_is_touched(rig_factory, tmp_path) -> None:
    out = tmp_path / "shared-out"
    out.mkdir()
    for i in range(5):
        (out / f"2024010{i}-120000-{100 + i}").mkdir()
    (out / "my-notes").mkdir()
    rig_factory(output_dir=out, keep_runs=3)
    left = sorted(p.name for p in out.iterdir())
    assert left == ["20240103-120000-103", "20240104-120000-104", "my-notes"]


def test_nothing_is_written_until_there_is_something_to_write(rig_factory) -> None:
    rig = rig_factory(driver="virtual", face={"save": "keyframes"})
    assert not rig.svc.run_dir.exists()
