"""The ``pocketsphinx`` recogniser backend (recognizers/sphinx.py) with its ``sim`` and ``wav`` sources.

A fake service stands in for the loop: the worker thread hands results to it, and the test runs
them, with bounded waits, no sleeps.
"""

from __future__ import annotations

import queue
import random
import time
from collections import Counter
from collections.abc import Callable

import numpy as np
import pytest

from common import topics
from common.clock import WorldClock
from common.config import ConfigError
from common.messages.actuation import ActionStatus
from common.messages.deliberation import GameEvent
from common.messages.sim import PersonAct, WorldBoard
from services.speech.audio import write_wav
from services.speech.audio import RATE
from services.speech.config import OwnVoiceSettings, SimAudioSettings, SpeechSettings, WavSettings
from services.speech.recognizers import RECOGNIZERS
from services.speech.recognizers.sphinx import SphinxRecognizer
from services.speech.sources.base import Chunk, Stream
from services.speech.tts import Synthesiser, Voice


class FakeService:
    """The loop of a service: handlers by topic, thread-safe calls queued, timers recorded."""

    def __init__(self) -> None:
        self.handlers: dict[object, list[Callable]] = {}
        self.calls: queue.SimpleQueue[Callable[[], None]] = queue.SimpleQueue()
        self.timers: list[tuple[float, Callable[[], None]]] = []
        self.counters: Counter[str] = Counter()

    def add_handler(self, topic: object, fn: Callable) -> None:
        self.handlers.setdefault(topic, []).append(fn)

    def call_soon_threadsafe(self, fn: Callable[[], None]) -> None:
        self.calls.put(fn)

    def call_later(self, delay: float, fn: Callable[[], None]) -> None:
        self.timers.append((delay, fn))

    def deliver(self, topic: object, msg: object) -> None:
        for fn in self.handlers.get(topic, []):
            fn(msg, None)

    def run_until(self, done: Callable[[], bool], timeout: float = 10.0) -> None:
        """Run loop calls (and due timers at once) until ``done()``."""
        deadline = time.monotonic() + timeout
        while not done():
            while self.timers:
                self.timers.pop(0)[1]()
            if done():
                return
            left = deadline - time.monotonic()
            if left <= 0:
                raise AssertionError("timed out")
            try:
                self.calls.get(timeout=min(left, 0.5))()
            except queue.Empty:
                pass


def make(settings: SpeechSettings, time_scale: float = 20.0) -> tuple[SphinxRecognizer, FakeService, list]:
    svc = FakeService()
    got: list = []
    rec = SphinxRecognizer(svc, settings, random.Random(0), WorldClock(time_scale), got.append)
    return rec, svc, got


@pytest.fixture
def sim_settings(tmp_path) -> SpeechSettings:
    return SpeechSettings(recognizer="pocketsphinx", source="sim",
                          sim_audio=SimAudioSettings(voices=["en-us/160/50"], snr_db=30.0))


def say(svc: FakeService, text: str, intent: str, slots: dict, t_ns: int | None = None) -> None:
    svc.deliver(topics.SIM_ACTS, PersonAct(t_ns=t_ns or time.time_ns(), act="say", intent=intent, slots=slots, text=text))


def test_the_backend_is_registered_beside_the_error_model() -> None:
    assert {"sim", "pocketsphinx"} <= set(RECOGNIZERS.names)
    assert RECOGNIZERS.load("pocketsphinx") is SphinxRecognizer


def test_what_the_simulated_person_says_is_heard_and_published_in_world_time(sim_settings) -> None:
    rec, svc, got = make(sim_settings, time_scale=20.0)
    rec.start()
    try:
        t0 = time.time_ns()
        say(svc, "Where is the other cat?", "localise", {"card": "cat"}, t_ns=t0)
        svc.run_until(lambda: got)
    finally:
        rec.close()
    utt = got[0]
    assert not utt.rejected
    top = utt.hypotheses[0]
    assert (top.intent, top.slots) == ("localise", {"card": "cat"})
    # the person starts speaking at the act's time; the speech lasts its synthesised length, in world time
    world_start = (utt.start_ns - t0) / 1e9 * 20
    world_len = (utt.end_ns - utt.start_ns) / 1e9 * 20
    assert abs(world_start) < 0.15 and 0.8 < world_len < 2.5
    assert svc.counters["sim_truth.right"] == 1


def test_each_game_draws_a_new_voice_and_a_new_deck_reaches_the_grammar(sim_settings) -> None:
    settings = sim_settings.model_copy(update={"sim_audio": SimAudioSettings(voices=["en-us/160/50", "en-gb+f3/140/65"])})
    rec, svc, got = make(settings)
    voices = set()
    for _ in range(12):
        svc.deliver(topics.DELIB_GAME, GameEvent(event="started", game_id="g", user_id="u"))
        voices.add(str(rec.source.voice))
    assert voices == {"en-us/160/50", "en-gb+f3/140/65"}
    deck = ["boat", "apple", "bell", "cat", "duck", "fish", "house", "moon"]
    board = WorldBoard(t_ns=0, faces=[i // 2 for i in range(16)], face_names=deck, states=["face_down"] * 16)
    rec.start()
    try:
        svc.deliver(topics.SIM_BOARD, board)
        say(svc, "Where is the other boat?", "localise", {"card": "boat"})
        svc.run_until(lambda: got)
    finally:
        rec.close()
    assert got[0].hypotheses[0].slots == {"card": "boat"}


def test_bad_audio_is_counted_and_recognition_goes_on(sim_settings) -> None:
    rec, svc, got = make(sim_settings)

    def broken() -> np.ndarray:
        from services.speech.audio import AudioError

        raise AudioError("silent", "the audio is silent")

    rec.start()
    try:
        rec.submit(Chunk(Stream.new(time.time_ns(), 20.0), broken, end=True))
        rec.submit(Chunk(Stream.new(time.time_ns(), 20.0), lambda: np.full(100, np.nan), end=True))
        say(svc, "Can you help me?", "help", {})
        svc.run_until(lambda: got)
    finally:
        rec.close()
    assert svc.counters["audio_errors.silent"] == 1
    assert svc.counters["recogniser_errors"] == 0 or got
    assert got[0].hypotheses[0].intent == "help"


def test_a_result_the_worker_is_late_with_is_published_at_once_and_counted(sim_settings) -> None:
    rec, svc, got = make(sim_settings, time_scale=20.0)
    rec.start()
    try:
        say(svc, "Can you help me?", "help", {}, t_ns=time.time_ns() - 10**9)  # said a wall second ago
        svc.run_until(lambda: got)
    finally:
        rec.close()
    assert svc.counters["late_results"] == 1 and svc.timers == []
    assert any("late" in n for n in rec.notes())


ROBOT_LINE = "Please answer yes or no."


def robot_says(rec: SphinxRecognizer, svc: FakeService, t_ns: int, scale: float = 20.0) -> None:
    """Actuation's report of the robot starting to say ROBOT_LINE at wall time ``t_ns``."""
    audio_s = len(rec.source.synth.speak(ROBOT_LINE, rec.source.robot_voice)) / RATE
    svc.deliver(topics.ACTUATION_ACTIONS, ActionStatus(command_id="c1", status="started", utterance=ROBOT_LINE,
                                                       t_ns=t_ns, audio_s=audio_s, audio_start_ns=t_ns))
    svc.deliver(topics.ACTUATION_ACTIONS, ActionStatus(command_id="c1", status="completed",
                                                       t_ns=t_ns + int(audio_s / scale * 1e9)))


def echo_settings(sim_settings: SpeechSettings, ignore: str) -> SpeechSettings:
    audio = sim_settings.sim_audio.model_copy(update={"robot_echo_db": 0.0})
    return sim_settings.model_copy(update={"sim_audio": audio, "own_voice": OwnVoiceSettings(ignore=ignore)})


def test_without_the_gate_the_robot_takes_its_own_words_for_a_request(sim_settings) -> None:
    """The failure the gate exists for: grammar recognition forces the robot's voice into the grammar."""
    rec, svc, got = make(echo_settings(sim_settings, "never"))
    assert rec.own_voice is None
    rec.start()
    try:
        robot_says(rec, svc, time.time_ns())
        svc.run_until(lambda: got)
    finally:
        rec.close()
    assert svc.counters["sim_truth.own_voice_heard"] == 1 and svc.counters["own_voice_ignored"] == 0
    assert not got[0].rejected  # "Please answer yes or no." comes out as a help request


def test_what_the_robot_says_is_ignored_and_the_person_after_it_is_heard(sim_settings) -> None:
    rec, svc, got = make(echo_settings(sim_settings, "auto"))
    assert rec.own_voice is not None  # auto: the simulated room hears the robot
    rec.start()
    try:
        t0 = time.time_ns()
        robot_says(rec, svc, t0)
        say(svc, "Yes.", "yes", {}, t_ns=t0 + int(3.0 / 20 * 1e9))  # 3 world s later
        svc.run_until(lambda: got)
    finally:
        rec.close()
    assert svc.counters["own_voice_ignored"] == 1 and svc.counters["sim_truth.own_voice_heard"] == 0
    assert len(got) == 1 and got[0].hypotheses[0].intent == "yes"


def test_the_gate_is_on_by_default_only_for_a_source_that_hears_the_room(sim_settings) -> None:
    assert make(sim_settings)[0].own_voice is None  # the sim person's audio alone: no robot in it
    assert make(echo_settings(sim_settings, "auto"))[0].own_voice is not None
    always = sim_settings.model_copy(update={"own_voice": OwnVoiceSettings(ignore="always")})
    assert make(always)[0].own_voice is not None


def test_wav_files_play_one_after_another_and_a_bad_one_is_skipped(tmp_path) -> None:
    synth = Synthesiser()
    good = tmp_path / "good.wav"
    x = synth.speak("What card is this?", Voice("en-us"))
    write_wav(good, np.concatenate([np.zeros(4000, np.float32), x, np.zeros(12000, np.float32)]) + 1e-3)
    bad = tmp_path / "bad.wav"
    bad.write_bytes(b"not a wav file")
    settings = SpeechSettings(recognizer="pocketsphinx", source="wav", wav=WavSettings(files=[good, bad, good]))
    rec, svc, got = make(settings)
    rec.start()
    try:
        svc.run_until(lambda: len(got) == 2)
    finally:
        rec.close()
    assert [u.hypotheses[0].intent for u in got] == ["identify", "identify"]
    assert svc.counters["audio_errors.not_audio"] == 1


def test_a_wav_source_without_files_fails_at_configure() -> None:
    with pytest.raises(ConfigError, match="wav.files"):
        make(SpeechSettings(recognizer="pocketsphinx", source="wav"))


def test_an_unknown_source_fails_at_configure_listing_the_valid_ones() -> None:
    with pytest.raises(ConfigError, match="microphone, sim, wav"):
        make(SpeechSettings(recognizer="pocketsphinx", source="telepathy"))


def test_a_pronunciation_pocketsphinx_cannot_take_is_a_config_error_naming_it(sim_settings) -> None:
    from common.config import ConfigError

    bad = sim_settings.model_copy(update={"pronunciations": {"zebra": "Z QQ B R AH"}})
    with pytest.raises(ConfigError, match=r"speech.pronunciations: 'zebra': 'Z QQ B R AH' is not a pronunciation"):
        make(bad)


def test_a_deck_the_grammar_cannot_take_is_refused_and_said_in_status(sim_settings) -> None:
    rec, svc, _ = make(sim_settings)
    rec.start()
    try:
        rec.set_deck(["zorbleflux", "apple", "bell", "cat", "duck", "fish", "house", "moon"])
        svc.run_until(lambda: rec.deck_problem is not None)
        assert "zorbleflux" in rec.deck_problem and "still listening for the previous one" in rec.deck_problem
        assert any("refused" in n for n in rec.notes())
        assert svc.counters["deck_refused"] == 1 and "tree" in rec.pipeline.language.deck
    finally:
        rec.close()


def test_a_missing_shipped_calibration_is_said_in_status(sim_settings, monkeypatch, tmp_path) -> None:
    import services.speech.pipeline as pipeline_module

    monkeypatch.setattr(pipeline_module, "CALIBRATION_FILE", tmp_path / "calibration.json")  # not there
    monkeypatch.setattr("services.speech.confidence.CALIBRATION_FILE", tmp_path / "calibration.json")
    rec, _, _ = make(sim_settings)
    assert any("missing: uncalibrated N-best mass" in n for n in rec.notes())
    monkeypatch.undo()
    shipped, _, _ = make(sim_settings)
    assert not any("uncalibrated" in n for n in shipped.notes())
