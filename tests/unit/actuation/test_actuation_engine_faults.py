"""A speech engine that misbehaves fails the line it was saying, and only that line.

Each test puts a stand-in for espeak-ng (a small script written at test time) in the real
synthesiser's place: one that crashes part-way, one that says nothing, one that hangs behind a
wrapper. The voice must report the line ``failed`` with the reason, leave no process behind and
say the next line with the real espeak-ng.
"""

from __future__ import annotations

import os
import sys
from pathlib import Path

import pytest

from common.config import ConfigError
from tests.unit.actuation.conftest import Rig, cmd

WAV_HEADER = '''\
import os, signal, struct, sys, time
sys.stdin.read()
out = sys.stdout.buffer
rate = 22050
out.write(b"RIFF" + struct.pack("<I", 0xFFFFFFFF) + b"WAVE" + b"fmt " + struct.pack("<IHHIIHH", 16, 1, 1, rate, rate * 2, 2, 16)
          + b"data" + struct.pack("<I", 0xFFFFFFFF))
out.flush()
'''
"""The start of every stand-in: read the text, write a streamed WAV header (as espeak-ng does)."""

ENGINE = WAV_HEADER + '''\
if {mode!r} == "silent":
    sys.exit(0)
out.write(b"\\x10\\x00" * (rate // 2))  # half a second of sound
out.flush()
if {mode!r} == "crash":
    os.kill(os.getpid(), signal.SIGSEGV)
'''


def _engine(tmp_path: Path, mode: str) -> str:
    path = tmp_path / f"espeak-{mode}"
    path.write_text(f"#!{sys.executable}\n" + ENGINE.format(mode=mode))
    path.chmod(0o755)
    return str(path)


def _wrapper_that_hangs(tmp_path: Path) -> str:
    """A shell wrapper whose own child keeps the output pipe open long after it is killed."""
    path = tmp_path / "espeak-wrapper"
    path.write_text("#!/bin/sh\ncat >/dev/null\nsleep 30\n")
    path.chmod(0o755)
    return str(path)


def _alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    try:
        return Path(f"/proc/{pid}/stat").read_text().split()[2] != "Z"
    except OSError:
        return False


def _say_then_recover(rig: Rig, exe: str, timeout: float = 15.0):
    good = rig.svc.voice.synth.exe
    rig.svc.voice.synth.exe = exe
    rig.send(cmd("bad", "A sentence the engine will not finish properly."))
    bad = rig.pump_until(lambda: rig.ended("bad"), timeout=timeout)
    rig.svc.voice.synth.exe = good
    rig.send(cmd("good", "Hello again."))
    good_end = rig.pump_until(lambda: rig.ended("good"), timeout=timeout)
    return bad, good_end


def test_an_engine_that_crashes_part_way_fails_the_line_it_was_saying(rig_factory, tmp_path: Path) -> None:
    bad, good = _say_then_recover(rig_factory(), _engine(tmp_path, "crash"))
    assert bad.status == "failed" and "killed by signal 11" in (bad.error or "")
    assert good.status == "completed"


def test_an_engine_that_says_nothing_fails_the_line(rig_factory, tmp_path: Path) -> None:
    rig = rig_factory()
    bad, good = _say_then_recover(rig, _engine(tmp_path, "silent"))
    assert bad.status == "failed" and "produced no audio" in (bad.error or "")
    assert rig.statuses("bad") == ["failed"]  # never "started": the person heard nothing
    assert good.status == "completed"


def test_a_voice_espeak_does_not_have_is_refused_at_start(tmp_path: Path) -> None:
    with pytest.raises(ConfigError, match="espeak-ng cannot speak with voice 'xx-nosuch'.*espeak_voice"):
        Rig(tmp_path, espeak_voice="xx-nosuch")


def test_a_hung_engine_behind_a_wrapper_is_killed_whole_and_the_next_line_is_said(rig_factory, tmp_path: Path) -> None:
    rig = rig_factory(limits={"synth_timeout_s": 1.0})  # room for the real espeak-ng of the next line
    bad, good = _say_then_recover(rig, _wrapper_that_hangs(tmp_path))
    assert bad.status == "failed" and "synthesis took over 1 s" in (bad.error or "")
    assert good.status == "completed"


def test_audio_output_that_cannot_open_leaves_no_engine_running(rig_factory, tmp_path: Path,
                                                               monkeypatch: pytest.MonkeyPatch) -> None:
    import subprocess

    rig = rig_factory()
    blocker = tmp_path / "not-a-folder"
    blocker.write_text("x")
    rig.svc.voice.sink.dir = blocker / "audio"  # the WAV sink cannot make its folder
    started: list[subprocess.Popen] = []
    real_popen = subprocess.Popen

    def popen(*a, **k):  # noqa: ANN002, ANN003, ANN202
        p = real_popen(*a, **k)
        started.append(p)
        return p

    monkeypatch.setattr(subprocess, "Popen", popen)
    rig.send(cmd("a", "This is a fairly long sentence, so that espeak fills its pipe. " * 5))
    end = rig.pump_until(lambda: rig.ended("a"))
    assert end.status == "failed"
    assert started and all(p.returncode is not None and not _alive(p.pid) for p in started)


SLOW = WAV_HEADER + '''\
for _ in range(20):  # 2 s of audio, handed over as it is made, over 2 s
    out.write(b"\\x10\\x00" * (rate // 10))
    out.flush()
    time.sleep(0.1)
'''


def test_a_slow_engine_that_keeps_streaming_is_not_cut_off_by_the_timeout(rig_factory, tmp_path: Path) -> None:
    path = tmp_path / "espeak-slow"
    path.write_text(f"#!{sys.executable}\n" + SLOW)
    path.chmod(0o755)
    rig = rig_factory(limits={"synth_timeout_s": 1.0})  # under the 2 s it takes, over any pause in it
    rig.svc.voice.synth.exe = str(path)
    rig.send(cmd("a", "A long line that a slow engine makes a little at a time."))
    end = rig.pump_until(lambda: rig.ended("a"))
    assert end.status == "completed", end.error
    assert rig.status("a", "started").audio_s == pytest.approx(2.0, abs=0.01)
