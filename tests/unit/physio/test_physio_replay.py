"""Recordings and replay: the file formats, known answers on recorded streams, exact reproduction."""

from __future__ import annotations

import json
import math
import random
from pathlib import Path

import pytest

from common.config import ConfigError
from services.physio.config import PhysioSettings, ReplaySettings
from services.physio.pipeline_config import MAX_GAP_S, PipelineConfig
from services.physio.recording import VERSION as RECORDING_VERSION, Item, Recorder, Recording, read_recording
from services.physio.sources.replay import ReplaySource, plan_items, play, replay_offline
from services.physio.timeline import PhysioCore, SampleEntry, SensorEntry

FIXTURES = Path(__file__).resolve().parents[2] / "fixtures" / "physio"
S = 1_000_000_000


def samples(entries) -> dict[float, SampleEntry]:
    return {e.t_ns / S: e for e in entries if isinstance(e, SampleEntry)}


def sensor(entries) -> list[tuple[float, str, float | None]]:
    return [(e.t_ns / S, e.state, e.baseline_bpm) for e in entries if isinstance(e, SensorEntry)]


def arousal_between(by_t: dict[float, SampleEntry], start: float, end: float) -> set[str]:
    return {s.arousal for t, s in by_t.items() if start <= t <= end}


# --- known answers on recorded streams ---------------------------------------------------------


def test_a_recorded_step_from_70_to_80_bpm_gives_its_known_arousal_timeline() -> None:
    entries = replay_offline(read_recording(FIXTURES / "step_70_to_80.csv"))
    by_t = samples(entries)
    assert sensor(entries) == [(5.0, "baseline_ready", 70.0), (35.0, "lost", None)]
    assert arousal_between(by_t, 0.0, 5.0) == {"unknown"}, "no arousal while the baseline is taken"
    assert arousal_between(by_t, 5.5, 14.5) == {"low"}
    assert arousal_between(by_t, 15.0, 30.0) == {"high"}, "high from the first reading after the step"
    assert by_t[15.0].delta_bpm == 10.0 and by_t[14.5].delta_bpm == 0.0
    assert by_t[32.0].valid and not by_t[32.5].valid and by_t[32.5].reason == "stale"
    assert max(by_t) == 40.0, "the tail runs 10 s past the last row"


def test_a_messy_recording_rejects_its_garbage_rows_and_still_gives_the_known_answers() -> None:
    rec = read_recording(FIXTURES / "messy.csv")
    assert [(e.line, e.reason) for e in rec.errors] == [
        (10, "replay.not_numeric"), (11, "replay.bad_time"), (12, "replay.bad_flag"), (13, "replay.malformed")]
    assert "'abc' is not a number" in rec.errors[0].message and "'soon'" in rec.errors[1].message
    entries = replay_offline(rec)
    by_t = samples(entries)
    assert sensor(entries) == [
        (5.0, "baseline_ready", 70.0),
        (24.5, "lost", None),        # 5 s after the last reading before the gap
        (28.0, "recovered", None),   # the first reading after it
        (35.0, "baseline_ready", 72.0),  # re-taken after the recorded game start at 30 s
        (54.5, "lost", None),
    ]
    assert (by_t[10.0].reason, by_t[10.5].reason) == ("out_of_range", "out_of_range")
    assert by_t[12.0].valid and by_t[12.0].bpm == 70, "a one-reading spike is an artefact: the value is held"
    assert by_t[21.5].valid and by_t[22.0].reason == "stale"
    assert arousal_between(by_t, 5.5, 29.5) <= {"low", "unknown"}
    assert arousal_between(by_t, 30.5, 35.0) == {"unknown"}, "a new game: a new baseline is being taken"
    assert arousal_between(by_t, 35.5, 39.5) == {"low"}
    assert arousal_between(by_t, 40.0, 49.5) == {"high"} and by_t[40.0].delta_bpm == 8.0


def test_a_live_recording_replays_to_exactly_the_timeline_the_live_service_published() -> None:
    rec = read_recording(FIXTURES / "ble_session.jsonl")
    # Recorded with the defaults of its day, before the baseline had modes: read as fixed.
    assert rec.header["source"] == "ble" and rec.pipeline == PipelineConfig(baseline="fixed")
    assert {s for _, s, _ in sensor(rec.outputs)} == {"baseline_ready", "lost", "recovered"}
    assert any(e.arousal == "high" for e in rec.outputs if isinstance(e, SampleEntry))
    replayed = replay_offline(rec, tail_s=0.0)
    assert replayed[: len(rec.outputs)] == rec.outputs
    assert len(replayed) - len(rec.outputs) <= 2, "only the grid points after the recorded run ended"


def run_source(host, path: Path, **replay) -> ReplaySource:
    host.settings = PhysioSettings(replay=ReplaySettings(path=path, start_delay_s=0.0, **replay))
    src = ReplaySource(host, host.settings)
    host.core = PhysioCore(src.pipeline_config())
    src.start()
    host.run_until(lambda: src.finished, timeout=10, what="the replay to finish")
    return src


@pytest.mark.parametrize("speed", [200.0, 20000.0])
def test_the_replay_source_publishes_the_offline_timeline_at_any_speed(host, speed: float) -> None:
    path = FIXTURES / "ble_session.jsonl"
    src = run_source(host, path, speed=speed)
    assert host.entries == replay_offline(read_recording(path))
    assert src.played == len(src.recording.items)
    assert host.events[0][0] == "replay.started" and host.events[-1][0] == "replay.finished"


def test_the_replay_source_reports_each_unusable_row_as_a_counted_source_error(host) -> None:
    run_source(host, FIXTURES / "messy.csv", speed=10000.0)
    assert [r for r, _ in host.errors] == ["replay.not_numeric", "replay.bad_time", "replay.bad_flag",
                                           "replay.malformed"]
    assert host.errors[0][1].startswith(f"{FIXTURES / 'messy.csv'}:10: ")


def test_with_games_from_the_bus_recorded_game_starts_are_not_played() -> None:
    rec = read_recording(FIXTURES / "messy.csv")
    assert [i.t_ns for i in plan_items(rec, "recording") if i.kind == "game_started"] == [0, 30 * S]
    assert [i for i in plan_items(rec, "bus") if i.kind == "game_started"] == []
    assert sensor(replay_offline(rec, games="bus"))[0][1] == "lost", "no game: no baseline"


def test_a_recording_without_game_starts_takes_its_baseline_from_its_first_row() -> None:
    items = plan_items(read_recording(FIXTURES / "step_70_to_80.csv"))
    assert items[0] == Item("game_started", 0, line=0) and items[1].kind == "reading"


# --- determinism of the replay grid ------------------------------------------------------------


def _random_items(rng: random.Random) -> list[Item]:
    items: list[Item] = []
    t = rng.randrange(0, 3 * S)
    for _ in range(rng.randrange(5, 60)):
        t += rng.choice([0, 1, S // 7, S // 2, S, 3 * S, 9 * S])
        jitter = -rng.randrange(0, S) if rng.random() < 0.1 else 0  # out of order now and then
        kind = rng.choices(["reading", "tick", "game_started"], [12, 2, 1])[0]
        bpm = rng.choice([None, 0, 70.0, 72.5, 90, 150, 250, float("nan")]) if rng.random() < 0.3 else 70 + rng.random() * 8
        items.append(Item(kind, t + jitter, bpm if kind == "reading" else None,
                          rng.choice([None, True, False]) if kind == "reading" else None))
    return items


@pytest.mark.parametrize("seed", range(40))
def test_the_replay_grid_ticks_change_no_output_only_when_it_appears(seed: int) -> None:
    rng = random.Random(seed)
    items = _random_items(rng)
    cfg = PipelineConfig(stale_after_s=rng.choice([1.0, 2.0]), sensor_lost_after_s=rng.choice([2.0, 5.0]),
                         arousal_on_samples=rng.choice([1, 3]))
    rec = Recording(Path("random"), items=items)
    tail = 6.0
    # Reference: the calls alone, then the grid advanced past the end.
    assert replay_offline(rec, cfg, games="bus", tail_s=tail) == _items_alone(rec, cfg, tail)


# --- the file formats --------------------------------------------------------------------------


def test_a_recorder_session_reads_back_call_for_call_including_non_finite_values(tmp_path: Path) -> None:
    path = tmp_path / "deep" / "rec.jsonl"
    cfg = PipelineConfig(arousal_threshold_bpm=6.0)
    rec = Recorder(path, "serial", cfg, flush_every=2)
    rec.open()
    core = PhysioCore(cfg, recorder=rec)
    calls = [("tick", 1 * S), ("game_started", 2 * S), ("reading", 3 * S, 70.5, True), ("reading", 4 * S, None, False),
             ("reading", 5 * S, float("inf"), None), ("reading", 6 * S, 71, None), ("tick", 6 * S), ("tick", 9 * S)]
    out = []
    for kind, t, *rest in calls:
        out += core.feed(t, *rest) if kind == "reading" else core.tick(t) if kind == "tick" else core.start_game(t)
    rec.close()
    back = read_recording(path)
    assert back.pipeline == cfg and back.header["source"] == "serial"
    assert back.outputs == out
    assert [(i.kind, i.t_ns) for i in back.items] == [(c[0], c[1]) for c in calls if c != ("tick", 6 * S)], \
        "a tick that does not move time on is not recorded"
    assert math.isinf(back.items[4].bpm) and back.items[3].contact is False
    assert replay_offline(back, tail_s=0.0)[: len(out)] == out


def test_sessions_append_and_any_one_of_them_can_be_replayed(tmp_path: Path) -> None:
    path = tmp_path / "rec.jsonl"
    for bpm in (60, 90):
        rec = Recorder(path, "sim", PipelineConfig())
        rec.open()
        core = PhysioCore(PipelineConfig(), recorder=rec)
        core.feed(S, bpm, None)
        rec.close()
    assert read_recording(path).items[0].bpm == 60
    assert read_recording(path, session=2).items[0].bpm == 90
    assert read_recording(path, session=-1).items[0].bpm == 90
    with pytest.raises(ConfigError, match="has 2 session"):
        read_recording(path, session=3)


def test_hand_written_json_lines_may_use_seconds_and_events_and_bad_lines_are_counted(tmp_path: Path) -> None:
    path = tmp_path / "hand.jsonl"
    path.write_text("\n".join([
        json.dumps({"t_s": 0.1, "bpm": 70}),
        json.dumps({"t_s": "0.6", "bpm": 71, "contact": True}),
        json.dumps({"t_s": 1.1, "event": "game_started"}),
        "{not json",
        json.dumps([1, 2]),
        json.dumps({"t_ns": 1.5, "bpm": 70}),
        json.dumps({"t_s": 2, "bpm": True}),
        json.dumps({"t_s": 3, "type": "heartbeat"}),
        json.dumps({"t_s": 4}),
    ]) + "\n")
    rec = read_recording(path)
    assert [(i.kind, i.t_ns, i.bpm) for i in rec.items] == [
        ("reading", 100_000_000, 70), ("reading", 600_000_000, 71), ("game_started", 1_100_000_000, None),
        ("reading", 4 * S, None)]
    assert [(e.line, e.reason) for e in rec.errors] == [
        (4, "replay.malformed"), (5, "replay.malformed"), (6, "replay.bad_time"), (7, "replay.not_numeric"),
        (8, "replay.unknown_type")]


@pytest.mark.parametrize(
    ("name", "content", "match"),
    [
        ("none.jsonl", None, "cannot read recording"),
        ("no_time.csv", "time,bpm\n1,70\n", "needs a header row with a t_s or t_ns column"),
        ("no_bpm.csv", "t_s,hr\n1,70\n", "needs a bpm column"),
        ("all_bad.csv", "t_s,bpm\nx,70\n", "holds no usable reading; first problem: line 2"),
        ("empty.jsonl", "", "holds no usable reading"),
    ],
)
def test_a_file_that_is_not_a_usable_recording_fails_at_configure(tmp_path: Path, name: str, content: str | None,
                                                                 match: str) -> None:
    path = tmp_path / name
    if content is not None:
        path.write_text(content)
    with pytest.raises(ConfigError, match=match):
        read_recording(path)


_READING = '{"type": "reading", "t_ns": 1000000000, "bpm": 70, "contact": true}\n'


def _header(**fields: object) -> str:
    return json.dumps({"type": "header", "format": "brian.physio.recording", "source": "ble", **fields}) + "\n"


def test_a_new_recording_says_it_is_version_2_and_records_its_baseline_mode(tmp_path: Path) -> None:
    path = tmp_path / "new.jsonl"
    rec = Recorder(path, "ble", PipelineConfig(baseline="fixed"))
    rec.open()
    rec.input("reading", S, 70.0, True)
    rec.close()
    back = read_recording(path)
    assert back.header["version"] == RECORDING_VERSION == 2
    assert back.header["pipeline"]["baseline"] == "fixed" and back.pipeline == PipelineConfig(baseline="fixed")


@pytest.mark.parametrize(("header", "baseline"), [
    ({"version": 1, "pipeline": {"arousal_threshold_bpm": 5.0}}, "fixed"),  # before the baseline had modes
    ({"version": 1, "pipeline": {"baseline": "tracking"}}, "tracking"),  # version 1 written with modes
    ({"pipeline": {"baseline_samples": 10}}, "fixed"),  # a hand-written header without a version is 1
    ({"version": 2, "pipeline": {"baseline": "fixed"}}, "fixed"),
])
def test_every_version_this_code_wrote_reads_with_the_baseline_it_was_recorded_with(
        tmp_path: Path, header: dict[str, object], baseline: str) -> None:
    path = tmp_path / "r.jsonl"
    path.write_text(_header(**header) + _READING, encoding="utf-8")
    rec = read_recording(path)
    assert rec.pipeline is not None and rec.pipeline.baseline == baseline and len(rec.items) == 1


@pytest.mark.parametrize(("header", "match"), [
    ({"version": 3}, r"r.jsonl:1: recorded in version 3 of brian.physio.recording; this code reads versions 1-2"),
    ({"version": "2"}, r"r.jsonl:1: the header's version must be an integer, got '2'"),
    ({"version": True}, r"r.jsonl:1: the header's version must be an integer, got True"),
    ({"version": 2.0}, r"r.jsonl:1: the header's version must be an integer, got 2.0"),
    ({"version": 2}, r"r.jsonl:1: a version-2 header must hold its pipeline settings"),
    ({"version": 0}, r"r.jsonl:1: recorded in version 0 of brian.physio.recording"),
    ({"version": 2, "format": "polar.export"}, r"r.jsonl:1: the header's format is 'polar.export', "
                                                r"not brian.physio.recording"),
    ({"version": 2, "pipeline": {"arousal_threshold_bpm": 5.0}}, r"r.jsonl:1: a version-2 header's pipeline "
                                                                  r"settings must name their baseline mode"),
])
def test_a_header_this_code_cannot_read_fails_at_configure_naming_what_is_wrong(
        tmp_path: Path, header: dict[str, object], match: str) -> None:
    path = tmp_path / "r.jsonl"
    path.write_text(_header(**header) + _READING, encoding="utf-8")
    with pytest.raises(ConfigError, match=match):
        read_recording(path)


def test_a_bad_header_of_another_session_does_not_stop_this_one_from_playing(tmp_path: Path) -> None:
    path = tmp_path / "r.jsonl"
    path.write_text(_header(version=2, pipeline={"baseline": "fixed"}) + _READING + _header(version=9) + _READING,
                    encoding="utf-8")
    assert read_recording(path, session=1).pipeline == PipelineConfig(baseline="fixed")
    with pytest.raises(ConfigError, match="version 9"):
        read_recording(path, session=2)


def test_the_replay_source_needs_a_path(host) -> None:
    with pytest.raises(ConfigError, match="physio.replay.path"):
        ReplaySource(host, PhysioSettings())


# --- bad rows that used to escape or cost without bound ------------------------------------------


@pytest.mark.parametrize("field", ["type", "event"])
@pytest.mark.parametrize("value", [["reading"], {"kind": "reading"}, 7])
def test_a_row_whose_type_is_not_a_name_is_one_bad_row_and_the_rest_plays(tmp_path: Path, field: str,
                                                                          value: object) -> None:
    path = tmp_path / "odd_type.jsonl"
    path.write_text("\n".join(json.dumps(row) for row in [
        {"t_s": 0, "bpm": 70}, {"t_s": 1, "bpm": 71}, {field: value, "t_s": 2, "bpm": 72}, {"t_s": 3, "bpm": 73},
    ]) + "\n")
    rec = read_recording(path)
    assert [i.bpm for i in rec.items] == [70, 71, 73]
    (err,) = rec.errors
    assert (err.line, err.reason) == (3, "replay.unknown_type")
    assert field in err.message and repr(value) in err.message
    assert replay_offline(rec)


def _far_time_csv(tmp_path: Path, far_s: float) -> Path:
    rows = ["t_s,bpm"] + [f"{t},{70 + t % 3}" for t in range(20)] + [f"{far_s:.0f},72"] + \
           [f"{t},{70 + t % 3}" for t in range(20, 60)]
    path = tmp_path / "far.csv"
    path.write_text("\n".join(rows) + "\n")
    return path


@pytest.mark.parametrize("far_s", [1e5, 1e6, 1.7e9, -1.7e9])
def test_a_row_far_from_both_its_neighbours_is_a_bad_time_and_the_rest_plays(tmp_path: Path, far_s: float) -> None:
    rec = read_recording(_far_time_csv(tmp_path, far_s))
    (err,) = rec.errors
    assert (err.line, err.reason) == (22, "replay.bad_time")
    assert "line 21" in err.message and "line 23" in err.message and f"{abs(far_s - 19):.0f} s" in err.message
    assert [i.t_ns // S for i in rec.items] == list(range(60))
    core = PhysioCore(PipelineConfig())
    for item in plan_items(rec):
        play(core, item)
    assert core.pipeline.counters["out_of_order"] == 0 and core.pipeline.counters["accepted"] == 60
    assert len(samples(replay_offline(rec))) < 200


@pytest.mark.parametrize("where", ["first", "last"])
def test_a_first_or_last_row_far_out_of_order_is_a_bad_time_and_the_rest_plays(tmp_path: Path, where: str) -> None:
    # The first row stamped 1.7e9 s made every later row out of order: the whole recording was lost.
    rows = [f"{t},{70 + t % 3}" for t in range(1, 60)]
    typo = "1700000000,72" if where == "first" else "-1700000000,72"
    path = tmp_path / "edge.csv"
    path.write_text("\n".join(["t_s,bpm"] + ([typo] + rows if where == "first" else rows + [typo])) + "\n")
    rec = read_recording(path)
    (err,) = rec.errors
    assert (err.line, err.reason) == ((2 if where == "first" else 61), "replay.bad_time")
    assert [i.t_ns // S for i in rec.items] == list(range(1, 60))


def test_a_first_row_long_before_the_rest_is_kept_as_a_pause(tmp_path: Path) -> None:
    path = tmp_path / "pause_first.csv"
    path.write_text("t_s,bpm\n0,70\n100000,71\n100001,72\n")
    rec = read_recording(path)
    assert rec.errors == [] and [i.bpm for i in rec.items] == [70, 71, 72]


def test_a_time_jump_the_rows_after_it_share_is_kept_as_a_pause(tmp_path: Path) -> None:
    path = tmp_path / "pause.csv"
    path.write_text("t_s,bpm\n0,70\n1,71\n100000,72\n100001,73\n")
    rec = read_recording(path)
    assert rec.errors == [] and [i.bpm for i in rec.items] == [70, 71, 72, 73]


def _items_alone(rec: Recording, cfg: PipelineConfig, tail: float) -> list:
    """What the recording's calls alone give, then the grid advanced ``tail`` seconds past the end."""
    core = PhysioCore(cfg)
    expected = []
    planned = plan_items(rec, "bus")
    for item in planned:
        expected += play(core, item)
    end = max(i.t_ns for i in planned) + round(tail * S)
    return expected + core.tick(-(-end // cfg.period_ns) * cfg.period_ns)


@pytest.mark.parametrize("gap_s", [MAX_GAP_S - 1, MAX_GAP_S - 0.25, MAX_GAP_S, MAX_GAP_S + 0.25, MAX_GAP_S + 0.5,
                                   MAX_GAP_S + 7, 1e6, 1.7e9])
@pytest.mark.parametrize("last_before", ["reading", "tick"])
def test_a_pause_longer_than_the_longest_gap_is_skipped_and_the_replay_ticks_still_change_nothing(
        gap_s: float, last_before: str) -> None:
    cfg = PipelineConfig()
    items = [Item("reading", round(t * S), 70.0 + t % 2) for t in (0.1, 0.6, 1.1, 1.6)]
    items.append(Item(last_before, round(9.3 * S), 71.0 if last_before == "reading" else None))
    later = round(9.3 * S + gap_s * S)
    items += [Item("reading", later + k * S // 2, 72.0) for k in range(4)]
    rec = Recording(Path("pause"), items=items)
    out = replay_offline(rec, cfg, games="bus", tail_s=3.0)
    assert out == _items_alone(rec, cfg, 3.0)
    grid = sorted(samples(out))
    if gap_s <= MAX_GAP_S:
        assert all(b - a == 0.5 for a, b in zip(grid, grid[1:])), "a pause up to the longest gap is walked in full"
    assert len(grid) < 2 * MAX_GAP_S / 0.5 + 100, "no pause is walked further than the longest gap allows"
    assert any(e.valid and e.bpm == 72.0 for t, e in samples(out).items() if t * S >= later)
