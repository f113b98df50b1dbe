"""The physio service's wiring, without a network: sources to pipeline to messages, counters, notes."""

from __future__ import annotations

import json
import logging
import time
from pathlib import Path

import pytest

from common import topics
from common.config import CommonSettings, ConfigError
from common.messages.deliberation import GameEvent
from common.messages.physio import HeartRate, SensorState
from common.messages.sim import RawHeartRate
from services.physio.config import PhysioConfig, PhysioSettings, ReplaySettings
from services.physio.recording import read_recording
from services.physio.service import PhysioService
from services.physio.sources.replay import replay_offline

S = 1_000_000_000
FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "physio"


def service(**physio) -> tuple[PhysioService, list]:
    svc = PhysioService(PhysioConfig(common=CommonSettings(robot="unit", time_scale=20.0),
                                     physio=PhysioSettings(**physio)))
    svc.configure()
    sent: list = []
    svc.publish = lambda topic, msg, corr=None, robot=None: sent.append((topic, msg))  # type: ignore[method-assign]
    return svc, sent


def of(sent: list, kind: type) -> list:
    return [m for _, m in sent if isinstance(m, kind)]


def test_readings_become_2hz_heart_rate_messages_with_baseline_and_arousal() -> None:
    svc, sent = service(source="sim")
    svc.start_game(0)
    for i in range(1, 16):
        svc.feed(i * S // 2, 70.0 if i <= 10 else 80.0, True)
    hr = of(sent, HeartRate)
    assert [m.arousal for m in hr] == ["unknown"] * 11 + ["high"] * 5  # grid 0 (no data yet), 0.5-5 s baseline
    assert hr[-1].baseline_bpm == 70.0 and hr[-1].delta_bpm == 10.0 and hr[-1].valid
    assert hr[1].t_ns - hr[0].t_ns == S // 2 // 20, "published in wall time: 0.5 world s at 20x"
    (ready,) = of(sent, SensorState)
    assert ready.state == "baseline_ready" and ready.baseline_bpm == 70.0
    assert "baseline ready: 70.0 bpm" in svc.status_notes()


def test_a_live_source_takes_a_baseline_at_start_so_a_restart_during_a_game_is_not_blind() -> None:
    # A game's start is announced once; a physio restarted during the game never hears it.
    svc, sent = service(source="sim")
    svc.on_start()
    t0 = svc.core.pipeline.now_ns
    for i in range(1, 16):
        svc.feed(t0 + i * S // 2, 70.0 if i <= 11 else 80.0, True)
    assert of(sent, HeartRate)[-1].arousal == "high"  # no game event: the baseline of the start
    assert "baseline ready: 70.0 bpm" in svc.status_notes()
    svc.game(GameEvent(event="started", game_id="g", user_id="u"), None)  # a game: a new one
    assert svc.core.baseline_bpm is None


def test_the_sim_source_feeds_the_world_s_readings_in_world_time() -> None:
    svc, _ = service(source="sim")
    ((topic, handler),) = svc._extra_handlers
    assert topic == topics.SIM_HEART_RATE
    wall = svc.clock.origin_wall_ns + S  # one wall second after the origin: 20 world seconds
    handler(RawHeartRate(t_ns=wall, bpm=None, contact=False), None)
    assert svc.core.pipeline.now_ns == 20 * S
    assert svc.counters["reading_rejected.no_contact"] == 1


def test_a_reading_stamped_far_ahead_of_this_clock_is_refused_and_the_next_ones_still_count(caplog) -> None:
    svc, _ = service(source="sim")
    ((_, handler),) = svc._extra_handlers
    wall = svc.clock.origin_wall_ns + S
    handler(RawHeartRate(t_ns=wall, bpm=70.0, contact=True), None)
    with caplog.at_level(logging.WARNING):
        handler(RawHeartRate(t_ns=wall + 86_400 * S, bpm=71.0, contact=True), None)  # a day ahead: a bad clock
    assert svc.counters["reading_rejected.future"] == 1 and "ahead of this clock" in caplog.text
    handler(RawHeartRate(t_ns=wall + S, bpm=72.0, contact=True), None)
    assert svc.counters["reading.accepted"] == 2  # not lost as out of order
    assert svc.core.pipeline.now_ns == 40 * S


def test_garbage_is_counted_by_reason_and_logged_but_the_service_goes_on(caplog) -> None:
    svc, sent = service(source="sim")
    caplog.set_level(logging.INFO, logger="services.physio.service")
    for i, bpm in enumerate(["72", 400, -5, float("nan"), 70.0], start=1):
        svc.feed(i * S, bpm, None)
    svc.source_error("serial.not_numeric", "line 'BPM: --' is not a number")
    c = svc.counters
    assert (c["reading_rejected.not_numeric"], c["reading_rejected.out_of_range"], c["reading_rejected.negative"],
            c["reading_rejected.not_finite"], c["reading.accepted"]) == (1, 1, 1, 1, 1)
    assert c["reading_rejected"] == 4 and c["source_rejected.serial.not_numeric"] == 1 and c["source_rejected"] == 1
    assert "rejected reading 400 at t=2.00 s: out_of_range (1 so far)" in caplog.text
    assert "'BPM: --' is not a number" in caplog.text
    assert of(sent, HeartRate)[-1].valid


def test_a_silent_sensor_is_reported_lost_and_then_recovered_and_status_follows() -> None:
    svc, sent = service(source="sim")
    svc.feed(S, 70.0, True)
    svc.tick(7 * S)
    assert svc.sensor_lost and "sensor lost" in svc.status_notes()
    svc.feed(8 * S, 71.0, True)
    states = [m.state for m in of(sent, SensorState)]
    assert states == ["lost", "recovered"] and not svc.sensor_lost


def test_a_game_from_the_bus_restarts_the_baseline_for_live_sources_but_not_for_a_recorded_replay() -> None:
    live, _ = service(source="sim")
    live.game(GameEvent(event="started", game_id="g", user_id="u"), None)
    live.game(GameEvent(event="ended", game_id="g", user_id="u"), None)
    assert live.core.pipeline.now_ns is not None and live.counters["games_ignored"] == 0
    rep, _ = service(source="replay", replay=ReplaySettings(path=FIXTURES / "step_70_to_80.csv"))
    rep.game(GameEvent(event="started", game_id="g", user_id="u"), None)
    assert rep.counters["games_ignored"] == 1 and rep.core.pipeline.now_ns is None


def test_a_replay_through_the_service_publishes_the_offline_timeline(monkeypatch) -> None:
    path = FIXTURES / "messy.csv"
    svc, sent = service(source="replay", replay=ReplaySettings(path=path, speed=1e6))
    timers: list = []
    monkeypatch.setattr(svc, "call_later", lambda delay, fn: timers.append(fn) or _Handle())
    svc.source.start()
    deadline = time.monotonic() + 5
    while timers and time.monotonic() < deadline:
        timers.pop(0)()
    assert svc.source.finished
    expected = replay_offline(read_recording(path))
    samples = [e for e in expected if hasattr(e, "arousal")]
    hr = of(sent, HeartRate)
    assert [(m.bpm, m.valid, m.reason, m.arousal, m.delta_bpm, m.baseline_bpm) for m in hr] == \
        [(e.bpm, e.valid, e.reason, e.arousal, e.delta_bpm, e.baseline_bpm) for e in samples]
    assert svc.counters["source_rejected"] == 4
    assert any("replay:" in n and "finished" in n for n in svc.status_notes())


class _Handle:
    def cancel(self) -> None:
        pass


def test_record_to_writes_a_replayable_session_and_a_bad_path_only_disables_recording(tmp_path: Path) -> None:
    path = tmp_path / "rec-{time}.jsonl"
    svc, _ = service(source="sim", record_to=path)
    svc.on_start()
    svc.start_game(0)
    for i in range(1, 14):
        svc.feed(i * S // 2, 70.0 + (i > 11) * 9, True)
    svc.tick(20 * S)
    svc.on_stop()
    (written,) = tmp_path.glob("rec-*.jsonl")
    header = json.loads(written.read_text().splitlines()[0])
    assert header["type"] == "header" and header["source"] == "sim"
    rec = read_recording(written)
    assert replay_offline(rec, tail_s=0)[: len(rec.outputs)] == rec.outputs
    (tmp_path / "file").write_text("")
    bad, _ = service(source="sim", record_to=tmp_path / "file" / "rec.jsonl")
    bad.on_start()
    bad.feed(S, 70.0, True)
    assert any("recording to" in n and "stopped" in n for n in bad.status_notes())
    bad.on_stop()


def test_an_unknown_source_fails_at_configure_listing_all_four() -> None:
    with pytest.raises(ConfigError, match="'pigeon'; valid: ble, replay, serial, sim"):
        service(source="pigeon")


def test_a_replay_service_whose_file_is_missing_fails_with_that_reason_alone(tmp_path: Path, caplog) -> None:
    missing = tmp_path / "missing.jsonl"
    svc = PhysioService(PhysioConfig(common=CommonSettings(robot="unit"),
                                     physio=PhysioSettings(source="replay", replay=ReplaySettings(path=missing))))
    with caplog.at_level(logging.INFO), pytest.raises(ConfigError, match="cannot read recording"):
        svc.run(install_signals=False)
    assert svc.counters["handler_errors"] == 0
    assert not [r for r in caplog.records if r.levelno >= logging.ERROR], "no on_stop traceback before the reason"


def test_a_sensor_lost_to_readings_stamped_in_the_past_says_a_clock_is_behind() -> None:
    svc, sent = service(source="sim")
    svc.start_game(0)
    for i in range(1, 5):
        svc.feed(i * S, 70.0, True)
    for i in range(12):  # a source whose clock went back a minute: every reading is "old"
        svc.feed(4 * S - 60 * S + i * S, 70.0, True)
        svc.tick(4 * S + (i + 1) * S)
    assert of(sent, SensorState)[-1].state == "lost"
    (note,) = [n for n in svc.status_notes() if n.startswith("readings are coming but refused")]
    assert "out_of_order (12 so far)" in note and "clock" in note


def test_a_sensor_reading_noise_says_so_in_status() -> None:
    import random

    rng = random.Random(5)
    svc, sent = service(source="sim")
    svc.start_game(0)
    for i in range(1, 12):
        svc.feed(i * S // 2, 70.0, True)
    for i in range(12, 80):
        svc.feed(i * S // 2, rng.uniform(40, 200), True)
    assert of(sent, HeartRate)[-1].reason == "poor_signal" and of(sent, HeartRate)[-1].arousal == "unknown"
    assert any(n.startswith("poor signal:") and "readings were artefacts" in n for n in svc.status_notes())
