"""The shared bounded field types and the decode errors that name what was wrong."""

from __future__ import annotations

import math

import msgpack
import pytest
from pydantic import BaseModel, ValidationError

from common import topics
from common.config import CommonSettings
from common.messages import DecodeError, decode, encode
from common.messages.base import MAX_DETAIL_CHARS
from common.messages.fields import MAX_PLAIN_DEPTH, PlainMap, PlainValue
from common.messages.physio import HeartRate
from common.messages.sim import RawHeartRate
from common.messages.system import Echo
from services.physio.config import PhysioConfig, PhysioSettings
from services.physio.service import PhysioService


def _env(kind: str, v: int, data: object, **over: object) -> bytes:
    obj = {"kind": kind, "v": v, "src": "t", "seq": 1, "ts_ns": 1, "corr": None, "data": data}
    obj.update(over)
    return msgpack.packb(obj)


def _detail(raw: bytes) -> str:
    with pytest.raises(DecodeError) as exc:
        decode(raw)
    assert exc.value.reason == "invalid"
    return exc.value.detail


class _Plain(BaseModel):
    m: PlainMap = {}
    v: PlainValue = None


@pytest.mark.parametrize("value", [None, True, -3, 2.5, "text", [1, [2, {"a": None}]], {"k": {"x": [1.0, "y"]}}])
def test_plain_values_accept_every_msgpack_native_shape(value: object) -> None:
    assert _Plain(v=value).v == value


@pytest.mark.parametrize(
    "value,where,problem",
    [
        ({"a": [1, math.nan]}, "a[1]", "not finite"),
        ({"a": {"b": "x" * 4097}}, "a.b", "string of 4097 characters"),
        ({"a": b"raw"}, "a", "bytes is not a plain value"),
        ({"a": 1e300}, "a", "outside"),
        ({"k" * 129: 1}, "", "map key"),
        ({"a": list(range(100_001))}, "a", "list of 100001 items"),
    ],
)
def test_plain_values_name_the_path_to_what_is_wrong(value: dict, where: str, problem: str) -> None:
    with pytest.raises(ValidationError) as exc:
        _Plain(m=value)
    msg = exc.value.errors()[0]["msg"]
    assert problem in msg and msg.startswith(f"Value error, {where or 'the value'}:")


def test_plain_values_are_nested_at_most_so_deep() -> None:
    deep: object = 1
    for _ in range(MAX_PLAIN_DEPTH + 2):
        deep = [deep]
    with pytest.raises(ValidationError, match="nested deeper"):
        _Plain(v=deep)


@pytest.mark.parametrize("bpm", [-5.0, 0.0, 400.0, 999.0])
def test_impossible_raw_heart_rates_reach_the_pipeline_and_are_counted_by_reason(bpm: float) -> None:
    # The bus lets impossible raw readings through: rejecting them is the pipeline's job.
    raw = encode(RawHeartRate(t_ns=1, bpm=bpm), src="sim", seq=1)
    _, msg = decode(raw, expect=RawHeartRate)
    svc = PhysioService(PhysioConfig(common=CommonSettings(robot="unit", time_scale=20.0),
                                     physio=PhysioSettings(source="sim")))
    svc.configure()
    svc.publish = lambda *a, **k: None  # type: ignore[method-assign]
    ((topic, handler),) = svc._extra_handlers
    assert topic == topics.SIM_HEART_RATE
    handler(msg.model_copy(update={"t_ns": svc.clock.origin_wall_ns + 10**9}), None)
    reason = "negative" if bpm < 0 else "out_of_range"
    assert svc.counters[f"reading_rejected.{reason}"] == 1


@pytest.mark.parametrize("bpm", [-1e300, 1e300, -1001.0, 1001.0])
def test_raw_heart_rates_beyond_any_sensor_s_scale_are_rejected_on_the_bus(bpm: float) -> None:
    detail = _detail(_env(RawHeartRate.KIND, RawHeartRate.VERSION, {"t_ns": 1, "bpm": bpm}))
    assert detail.startswith("sim.heart_rate v2: bpm: Input should be") and "1000" in detail


def test_a_decode_error_names_the_field_its_problem_and_the_value() -> None:
    detail = _detail(_env(HeartRate.KIND, HeartRate.VERSION, {"t_ns": 1, "bpm": 301.0, "valid": True}))
    assert detail == "physio.heart_rate v2: bpm: Input should be less than or equal to 300 (got 301.0)"


def test_a_decode_error_drops_union_branch_tags_from_the_field_path() -> None:
    data = {"command_id": "c", "game_id": "g", "behaviour": "b", "utterance": "u", "emotion": "happy",
            "params": {"intent": "x" * 300}}
    detail = _detail(_env("deliberation.behaviour", 2, data))
    assert detail == ("deliberation.behaviour v2: params.intent: String should have at most 256 characters "
                      "(got a str of 300)")


def test_a_decode_error_inside_a_free_map_names_the_path_below_the_field() -> None:
    data = {"event": "ended", "game_id": "g", "user_id": "u", "stats": {"rounds": [1, math.inf]}}
    detail = _detail(_env("deliberation.game", 2, data))
    assert detail == "deliberation.game v2: stats.rounds[1]: number is not finite (inf)"


def test_a_decode_error_counts_the_other_wrong_fields_and_stays_short() -> None:
    detail = _detail(_env(Echo.KIND, Echo.VERSION, {"n": -1, "body": b"x" * (2**20 + 1)}))
    assert detail.startswith("system.echo v2: n: Input should be greater than or equal to 0 (got -1)")
    assert detail.endswith("; and 1 more field")
    long_key = _detail(_env("deliberation.policy_request", 2, {"state": {"k" * 5000: 1}}))
    assert len(long_key) <= MAX_DETAIL_CHARS and "(5000 characters)" in long_key


@pytest.mark.parametrize(
    "over,problem",
    [({"src": "s" * 65}, "src has 65 characters"), ({"corr": "c" * 129}, "corr has 129 characters"),
     ({"seq": -1}, "non-negative"), ({"ts_ns": -5}, "non-negative"), ({"seq": True}, "non-negative")],
)
def test_envelope_fields_are_bounded(over: dict, problem: str) -> None:
    with pytest.raises(DecodeError) as exc:
        decode(_env(Echo.KIND, Echo.VERSION, {"n": 1}, **over))
    assert exc.value.reason == "not_envelope" and problem in exc.value.detail
