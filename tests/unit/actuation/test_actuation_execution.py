"""Behaviour execution: real durations, order, urgent interruption, stop, failures."""

from __future__ import annotations

import wave

import numpy as np
import pytest

from services.actuation.config import DEFAULT_GESTURES
from services.actuation.speech.base import SpeechError
from tests.unit.actuation.conftest import cmd

LONG = "Hi, my name is Brian. I am glad you want to play the memory game with me. Let's start."


def wav_seconds(path: str) -> float:
    with wave.open(path) as w:
        return w.getnframes() / w.getframerate()


def test_the_started_duration_is_the_synthesised_audios_length(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)
    rig.send(cmd("a", LONG, gesture="wave"))
    rig.pump_until(lambda: rig.ended("a"))
    started, completed = rig.actions("a")
    assert (started.status, completed.status) == ("started", "completed")
    assert started.audio_file and started.audio_s == pytest.approx(wav_seconds(started.audio_file), abs=1e-3)
    assert started.duration_s == pytest.approx(started.audio_s, abs=1e-3) and 4.0 < started.duration_s < 9.0
    assert completed.duration_s == started.duration_s
    assert started.audio_start_ns is not None and started.t_ns == started.audio_start_ns


def test_a_gesture_longer_than_the_speech_sets_the_duration(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)
    rig.send(cmd("a", "Yes.", gesture="wave"))
    started = rig.pump_until(lambda: rig.status("a", "started"))
    assert started.audio_s < DEFAULT_GESTURES["wave"]
    assert started.duration_s == pytest.approx(DEFAULT_GESTURES["wave"])


def test_completion_waits_for_the_audio_length_in_world_time(rig_factory) -> None:
    rig = rig_factory(time_scale=20)
    rig.send(cmd("a", "Those two do not match. Please turn both cards face down again."))
    rig.pump_until(lambda: rig.ended("a"))
    started, completed = rig.actions("a")
    wall_s = (completed.t_ns - started.audio_start_ns) / 1e9
    assert wall_s >= started.duration_s / 20 - 0.005
    assert wall_s < started.duration_s / 20 + 0.5


def test_commands_run_one_at_a_time_in_the_order_received(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)
    for i in range(3):
        rig.send(cmd(f"c{i}", f"Card number {i + 1}."))
    rig.pump_until(lambda: rig.ended("c2"))
    seq = [(a.command_id, a.status) for a in rig.actions()]
    assert seq == [("c0", "started"), ("c0", "completed"), ("c1", "started"), ("c1", "completed"),
                   ("c2", "started"), ("c2", "completed")]
    files = [rig.status(f"c{i}", "started").audio_file for i in range(3)]
    assert files == sorted(files) and len(set(files)) == 3


def test_an_urgent_command_interrupts_the_current_one_and_drops_the_queue(rig_factory) -> None:
    rig = rig_factory(time_scale=1)
    rig.send(cmd("long", LONG))
    rig.send(cmd("queued", "I will never be said."))
    first = rig.pump_until(lambda: rig.status("long", "started"))
    rig.send(cmd("urgent", "Stop, please look here.", urgent=True))
    interrupted = rig.status("long", "interrupted")
    assert interrupted is not None and interrupted.error == "superseded by an urgent command"
    assert interrupted.duration_s < first.duration_s
    assert rig.statuses("queued") == ["interrupted"]
    rig.pump_until(lambda: rig.status("urgent", "started"))
    assert [a.command_id for a in rig.actions()].index("urgent") > [a.command_id for a in rig.actions()].index("queued")


def test_an_urgent_command_during_synthesis_interrupts_before_anything_started(rig_factory) -> None:
    rig = rig_factory(time_scale=1)
    rig.send(cmd("a", LONG))
    rig.send(cmd("b", "Look here.", urgent=True))  # no loop turn between: "a" is still synthesising
    assert rig.statuses("a") == ["interrupted"]
    done = rig.pump_until(lambda: rig.status("b", "started"))
    assert done.audio_file.endswith("-b.wav")


def test_a_stop_halts_at_once_drops_the_queue_and_leaves_the_robot_idle(rig_factory) -> None:
    rig = rig_factory(time_scale=1, driver="virtual")
    rig.send(cmd("a", LONG, emotion="happy", gesture="wave"))
    rig.send(cmd("b", "Next one."))
    rig.pump_until(lambda: rig.status("a", "started"))
    rig.stop("operator")
    assert rig.statuses("a") == ["started", "interrupted"]
    assert rig.status("a", "interrupted").error == "stop: operator"
    assert rig.statuses("b") == ["interrupted"]
    assert rig.idle()
    last = rig.frames()[-1]
    assert (last.emotion, last.gesture, last.speaking) == ("neutral", "none", False)
    rig.send(cmd("c", "Ready again."))
    rig.pump_until(lambda: rig.status("c", "started"))


def test_a_full_queue_rejects_rather_than_delaying_without_bound(rig_factory) -> None:
    rig = rig_factory(time_scale=1, max_queue=2)
    for i in range(4):
        rig.send(cmd(f"c{i}", LONG))
    assert rig.statuses("c3") == ["rejected"]
    assert rig.status("c3", "rejected").error == "queue full (2)"


def test_without_a_synthesiser_the_duration_is_estimated_from_the_words(rig_factory) -> None:
    rig = rig_factory(time_scale=1000, tts="none")
    rig.send(cmd("a", "one two three four five six seven eight nine ten"))
    started = rig.pump_until(lambda: rig.status("a", "started"))
    assert started.duration_s == pytest.approx(10 / 2.5 + 0.4)
    assert started.audio_s is None and started.audio_file is None
    assert rig.svc.backends() == {"driver": "log", "tts": "none", "audio": "none"}


class _BrokenSynth:
    name = "broken"

    def stream(self, text, params):
        raise SpeechError("the synthesiser is on fire")

    def abort(self) -> None: ...

    def close(self) -> None: ...


def test_a_speech_failure_fails_that_command_and_the_next_one_runs(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)
    good = rig.svc.voice.synth
    rig.svc.voice.synth = _BrokenSynth()
    rig.send(cmd("a", "This will fail."))
    failed = rig.pump_until(lambda: rig.ended("a"))
    assert failed.status == "failed" and failed.error == "speech: the synthesiser is on fire"
    rig.svc.voice.synth = good
    rig.send(cmd("b", "This will work."))
    assert rig.pump_until(lambda: rig.ended("b")).status == "completed"


def test_a_driver_failure_fails_that_command_and_the_queue_goes_on(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)

    def explode(act):
        raise RuntimeError("servo bus down")

    real = rig.svc.driver.perform
    rig.svc.driver.perform = explode
    rig.send(cmd("a", "First."))
    rig.svc.driver.perform = real
    rig.send(cmd("b", "Second."))
    assert rig.statuses("a") == ["failed"] and rig.status("a", "failed").error == "driver: servo bus down"
    assert rig.pump_until(lambda: rig.ended("b")).status == "completed"


def test_the_synthesised_audio_is_what_was_written(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)
    rig.send(cmd("a", "Well done, you found the two apple cards!", emotion="happy"))
    started = rig.pump_until(lambda: rig.status("a", "started"))
    with wave.open(started.audio_file) as w:
        audio = np.frombuffer(w.readframes(w.getnframes()), "<i2")
    assert np.abs(audio.astype(np.int32)).max() > 2000
    assert started.sent["voice"] == {"tts": "espeak", "audio": "wav", "rate": 170, "pitch": 68, "volume": 110}


def test_speech_longer_than_the_limit_is_cut_there_and_the_cut_reported(rig_factory) -> None:
    rig = rig_factory(time_scale=1000, limits={"max_speech_s": 1.0})
    rig.send(cmd("a", LONG))
    started = rig.pump_until(lambda: rig.status("a", "started"))
    assert started.audio_s == pytest.approx(1.0, abs=0.01) and started.sent["speech_cut_at_s"] == 1.0
    assert wav_seconds(started.audio_file) == pytest.approx(1.0, abs=0.01)


class _HungSynth:
    name = "hung"

    def __init__(self) -> None:
        import threading

        self.released = threading.Event()

    def stream(self, text, params):
        def chunks():
            self.released.wait(10)
            yield np.zeros(10, np.int16)

        return 22050, chunks()

    def abort(self) -> None:
        self.released.set()

    def close(self) -> None:
        self.released.set()


def test_a_hung_synthesiser_fails_the_command_after_the_timeout_and_frees_the_robot(rig_factory) -> None:
    rig = rig_factory(time_scale=1000, limits={"synth_timeout_s": 0.2})
    good, rig.svc.voice.synth = rig.svc.voice.synth, _HungSynth()
    rig.send(cmd("a", "Hello."))
    failed = rig.pump_until(lambda: rig.ended("a"), timeout=5)
    assert failed.status == "failed" and failed.error == "speech: synthesis took over 0.2 s"
    rig.svc.voice.synth = good
    rig.send(cmd("b", "Hello again."))
    assert rig.pump_until(lambda: rig.ended("b")).status == "completed"


def test_a_stop_for_one_command_cuts_it_short_and_the_next_one_still_runs(rig_factory) -> None:
    rig = rig_factory(time_scale=1, driver="dryrun")
    rig.send(cmd("a", LONG, gesture="wave"))
    rig.send(cmd("b", "Next one."))
    rig.send(cmd("c", "And this one."))
    rig.pump_until(lambda: rig.status("a", "started"))
    rig.stop("done already", command_id="c")  # waiting: dropped, nothing else touched
    assert rig.statuses("c") == ["interrupted"] and rig.statuses("a") == ["started"]
    rig.stop("done already", command_id="a")  # being performed: cut short, back to rest
    assert rig.statuses("a") == ["started", "interrupted"]
    assert rig.status("a", "interrupted").error == "cut short: done already"
    assert rig.svc.driver.stops == 0  # not the emergency halt
    rig.pump_until(lambda: rig.status("b", "started"))
    rig.stop("late", command_id="a")  # already ended: left alone
    assert rig.statuses("b")[-1] in ("started", "completed") and "interrupted" not in rig.statuses("b")


def test_a_command_whose_id_is_already_running_or_queued_is_ignored_not_said_twice(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)
    rig.send(cmd("a", "Hello there."))
    rig.send(cmd("b", "How are you?"))
    rig.send(cmd("a", "Hello there."))  # again, while it runs
    rig.send(cmd("b", "How are you?"))  # again, while it waits
    rig.pump_until(lambda: rig.ended("b"))
    assert rig.statuses("a") == ["started", "completed"] and rig.statuses("b") == ["started", "completed"]
    assert rig.svc.counters["commands.duplicate"] == 2
    rig.send(cmd("a", "Hello again."))  # once it has ended, the id is free
    rig.pump_until(lambda: len(rig.statuses("a")) == 4)
