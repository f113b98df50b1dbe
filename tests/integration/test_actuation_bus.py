"""The actuation service as its own process: commands over the bus, real audio, face frames."""

from __future__ import annotations

import wave
from pathlib import Path

import cv2
import msgpack
import numpy as np
import pytest

from common import topics
from common.bus import Publisher
from common.messages.base import encode
from common.messages.deliberation import BehaviourCommand, StopCommand
from common.messages.system import StatusRequest

RECORD = (topics.ACTUATION_ACTIONS, topics.ACTUATION_FACE)
LONG = "Hi, my name is Brian. I am glad you want to play the memory game with me. Let's start."


def command(cid: str, text: str, **kw) -> BehaviourCommand:
    return BehaviourCommand(command_id=cid, game_id="g1", behaviour=kw.pop("behaviour", "encourage"), utterance=text,
                            emotion=kw.pop("emotion", "neutral"), **kw)


def statuses(system, cid: str) -> list[str]:
    return [a.status for a in system.messages(topics.ACTUATION_ACTIONS) if a.command_id == cid]


def test_commands_over_the_bus_are_spoken_to_wav_shown_on_the_face_and_reported(system_factory) -> None:
    system = system_factory(services=["actuation"], env={"BRIAN_ACTUATION__FACE__SAVE": "keyframes",
                                                                   "BRIAN_ACTUATION__FACE__STREAM": "true"}).start(RECORD)
    pub = Publisher(system.bus, topics.DELIB_BEHAVIOUR, system.robot)
    pub.put(command("c1", "Well done, you found the two apple cards!", emotion="happy", gesture="clap"))
    pub.put(command("c2", "Try the card at B2.", emotion="sad", gesture="point", cell=5))
    system.wait_for(lambda: statuses(system, "c2") == ["started", "completed"], 20, "both commands performed")
    assert statuses(system, "c1") == ["started", "completed"]

    started = {a.command_id: a for a in system.messages(topics.ACTUATION_ACTIONS) if a.status == "started"}
    for cid in ("c1", "c2"):
        with wave.open(started[cid].audio_file) as w:
            assert w.getnframes() / w.getframerate() == pytest.approx(started[cid].audio_s, abs=1e-3)
            assert started[cid].duration_s == started[cid].audio_s
            audio = np.frombuffer(w.readframes(w.getnframes()), "<i2")
        assert np.abs(audio.astype(np.int32)).max() > 2000
        png = Path(started[cid].sent["frame_file"])
        assert png.parent.name == "face" and cv2.imread(str(png)).shape == (240, 240, 3)

    frames = system.messages(topics.ACTUATION_FACE)
    assert frames and {f.emotion for f in frames} >= {"sad"}
    img = cv2.imdecode(np.frombuffer(frames[-1].png, np.uint8), cv2.IMREAD_COLOR)
    assert img.shape == (frames[-1].height, frames[-1].width, 3)

    st = system.bus.query(topics.status_queryable("actuation"), system.robot, StatusRequest())
    assert st.backends == {"driver": "virtual", "tts": "espeak", "audio": "wav"}
    assert st.counters["actions.completed"] == 2
    assert any(n.startswith("speech: espeak to WAV files in ") for n in st.notes)


def test_bad_commands_are_rejected_on_the_bus_with_the_reason(system_factory) -> None:
    system = system_factory(services=["actuation"]).start(RECORD)
    pub = Publisher(system.bus, topics.DELIB_BEHAVIOUR, system.robot)
    pub.put(command("bad-gesture", "Hello.", gesture="moonwalk"))
    pub.put(command("blank", "   "))
    huge = {"command_id": "huge", "game_id": "g1", "behaviour": "encourage", "utterance": "blah " * 200,
            "emotion": "neutral"}
    system.bus.session.put(topics.DELIB_BEHAVIOUR.key(system.robot), msgpack.packb(
        {"kind": BehaviourCommand.KIND, "v": BehaviourCommand.VERSION, "src": "fuzz", "seq": 1, "ts_ns": 1,
         "corr": None, "data": huge}))
    system.bus.session.put(topics.DELIB_BEHAVIOUR.key(system.robot), encode(
        command("after", "Still working."), src="test", seq=2))

    system.wait_for(lambda: statuses(system, "after") == ["started", "completed"], 20, "the good command after them")
    reasons = {a.command_id: a.error for a in system.messages(topics.ACTUATION_ACTIONS) if a.status == "rejected"}
    assert reasons["bad-gesture"].startswith("unknown gesture 'moonwalk'; known: clap,")
    assert reasons["blank"] == "empty utterance"
    assert reasons["huge"] == (f"invalid command: deliberation.behaviour v{BehaviourCommand.VERSION}: utterance: "
                               "String should have at most 600 characters (got a str of 1000)")
    st = system.bus.query(topics.status_queryable("actuation"), system.robot, StatusRequest())
    assert st.counters["rejected.command"] == 3 and st.counters["rejected.invalid"] == 1


def test_a_stop_on_the_bus_halts_the_robot_mid_sentence(system_factory) -> None:
    system = system_factory(services=["actuation"], env={"BRIAN_COMMON__TIME_SCALE": "1",
                                                         "BRIAN_ACTUATION__FACE__STREAM": "true"}).start(RECORD)
    Publisher(system.bus, topics.DELIB_BEHAVIOUR, system.robot).put(command("long", LONG, emotion="happy"))
    system.wait_for(lambda: "started" in statuses(system, "long"), 20, "the greeting to start")
    Publisher(system.bus, topics.DELIB_STOP, system.robot).put(StopCommand(reason="operator"))
    system.wait_for(lambda: statuses(system, "long") == ["started", "interrupted"], 10, "the stop")
    end = [a for a in system.messages(topics.ACTUATION_ACTIONS) if a.command_id == "long"][-1]
    assert end.error == "stop: operator" and end.duration_s < 6.0
    system.wait_for(lambda: (f := system.messages(topics.ACTUATION_FACE)) and not f[-1].speaking
                    and f[-1].emotion == "neutral", 10, "a neutral, silent face")
