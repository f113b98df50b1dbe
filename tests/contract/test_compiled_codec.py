"""The compiled codec (:mod:`common.messages.compiled`) agrees with the pydantic path.

It may only accept what the pydantic path accepts, and then give the same envelope, the same
message (field for field, type for type) and the same bytes. Checked on every kind's example,
every out-of-bounds mutation of it, and a seeded fuzz of wrong-typed values in every field.
"""

from __future__ import annotations

import math
import random
from typing import Any

import msgpack
import pytest
from pydantic import Field

from common.messages import DecodeError, decode, encode
from common.messages import base, compiled
from common.messages.base import Message, registry
from common.messages.compiled import codec_for, why_not_compiled
from common.messages.deliberation import PolicyReply, PolicyRequest
from tests.contract.examples import EXAMPLES
from tests.contract.mutations import mutations

COMPILED = [m for m in EXAMPLES if codec_for(type(m)) is not None]
_PALETTE: list[Any] = [
    None, True, False, 0, 1, -1, 3, 1.0, 2.5, -0.0, math.nan, math.inf, -math.inf, 2**63 - 1, 2**63, 2**64 - 1,
    -(2**63), 1e300, "", "x", "1", "true", "face_up", "x" * 65, "x" * 2001, b"", b"x", [], [1], ["a"], [None], {},
    {"k": 1}, {"k": "v"}, {"k": 1.5}, {1: 2},
]


def _raw(kind: str, v: int, data: Any, envelope: dict[str, Any] | None = None) -> bytes:
    return msgpack.packb({"kind": kind, "v": v, "src": "t", "seq": 1, "ts_ns": 1, "corr": None, "data": data,
                          **(envelope or {})}, use_bin_type=True)


def _same(a: Any, b: Any) -> bool:
    """Equal, and of the same types all the way down (3 == 3.0 is not the same value here)."""
    if type(a) is not type(b):
        return False
    if isinstance(a, dict):
        return a.keys() == b.keys() and all(_same(a[k], b[k]) for k in a)
    if isinstance(a, list):
        return len(a) == len(b) and all(_same(x, y) for x, y in zip(a, b))
    return a == b or (isinstance(a, float) and math.isnan(a) and math.isnan(b))


def _agree(model: type[Message], raw: bytes) -> str:
    """Who answered (``compiled``, or ``pydantic`` when the compiled path deferred); fails the test
    if the compiled path accepted what the pydantic path refuses, or gave something else."""
    codec = codec_for(model)
    assert codec is not None
    fast = codec.decode(raw)
    try:
        slow = decode(raw, expect=model, compiled=False)
    except DecodeError as exc:
        assert fast is None, f"{model.KIND}: compiled accepted what pydantic rejects ({exc})"
        return "pydantic"
    if fast is None:
        return "pydantic"  # stricter is allowed: the pydantic path answers instead
    assert fast[0] == slow[0]
    assert type(fast[1]) is type(slow[1]) and _same(fast[1].__dict__, slow[1].__dict__), (fast[1], slow[1])
    assert fast[1] == slow[1]
    return "compiled"


def test_the_hot_kinds_are_compiled_and_every_other_kind_says_why_not() -> None:
    kinds = {m.KIND for m in COMPILED}
    assert {"deliberation.policy_request", "deliberation.policy_reply", "deliberation.behaviour",
            "deliberation.decision", "deliberation.stop", "physio.heart_rate", "system.echo",
            "system.status_request", "system.error", "sim.heart_rate"} <= kinds
    for model in registry().values():
        assert (codec_for(model) is None) == bool(why_not_compiled(model)), model.KIND
    # A validator function, nested models or free JSON-like values keep a kind on the pydantic path.
    assert "function-after" in why_not_compiled(registry()[("speech.utterance", 2)])
    assert "model field" in why_not_compiled(registry()[("vision.board", 2)])


@pytest.mark.parametrize("msg", COMPILED, ids=lambda m: m.KIND)
def test_every_compiled_example_decodes_as_pydantic_decodes_it_and_encodes_to_the_same_bytes(msg: Message) -> None:
    raw = encode(msg, src="svc", seq=7, corr="c-1", ts_ns=123)
    expected = msgpack.packb({"kind": msg.KIND, "v": msg.VERSION, "src": "svc", "seq": 7, "ts_ns": 123,
                              "corr": "c-1", "data": msg.__pydantic_serializer__.to_python(msg)}, use_bin_type=True)
    assert raw == expected
    assert codec_for(type(msg)).decode(raw) is not None, "the compiled path was not taken"
    assert _agree(type(msg), raw) == "compiled"
    _, back = decode(raw, expect=type(msg))
    assert back == msg and back.model_dump() == msg.model_dump()
    assert encode(back, src="svc", seq=7, corr="c-1", ts_ns=123) == raw
    with pytest.raises(Exception):  # still frozen
        back.__setattr__(next(iter(type(msg).model_fields)), None)


@pytest.mark.parametrize("msg", COMPILED, ids=lambda m: m.KIND)
def test_every_out_of_bounds_mutation_is_refused_by_the_compiled_path(msg: Message) -> None:
    found = mutations(msg)
    for m in found:
        raw = _raw(msg.KIND, msg.VERSION, m.data)
        assert codec_for(type(msg)).decode(raw) is None, m.name
        with pytest.raises(DecodeError):  # and the error is the pydantic path's, naming the field
            decode(raw, expect=type(msg))
    assert found or msg.KIND == "system.status_request"


@pytest.mark.parametrize("msg", COMPILED, ids=lambda m: m.KIND)
def test_a_seeded_fuzz_of_wrong_values_in_every_field_never_makes_the_paths_disagree(msg: Message) -> None:
    rng = random.Random(sum(map(ord, msg.KIND)))
    data = msg.__pydantic_serializer__.to_python(msg)
    seen = {"compiled": 0, "pydantic": 0}
    seen[_agree(type(msg), _raw(msg.KIND, msg.VERSION, data))] += 1
    for name in list(type(msg).model_fields) + ["unknown_field"]:
        for value in _PALETTE + [rng.choice(_PALETTE) for _ in range(5)]:
            seen[_agree(type(msg), _raw(msg.KIND, msg.VERSION, {**data, name: value}))] += 1
        if name in data:
            seen[_agree(type(msg), _raw(msg.KIND, msg.VERSION, {k: v for k, v in data.items() if k != name}))] += 1
        inner = data.get(name)
        if isinstance(inner, (list, dict)) and inner:  # one level down: an item or a map value
            for value in _PALETTE:
                changed = [value, *inner[1:]] if isinstance(inner, list) else {**inner, next(iter(inner)): value}
                seen[_agree(type(msg), _raw(msg.KIND, msg.VERSION, {**data, name: changed}))] += 1
    assert seen["compiled"] > 0 and seen["pydantic"] > 0, seen


@pytest.mark.parametrize(("envelope", "data"), [
    ({"v": 1}, None), ({"kind": "deliberation.policy_reply"}, None), ({"seq": -1}, None), ({"ts_ns": True}, None),
    ({"src": "s" * 65}, None), ({"corr": "c" * 129}, None), ({"corr": 5}, None),
    ({}, []), ({}, "state"),
])
def test_the_envelope_is_checked_as_the_pydantic_path_checks_it(envelope: dict, data: Any) -> None:
    body = {"user_id": "u", "state": {"face_up": 1}} if data is None else data
    assert _agree(PolicyRequest, _raw(PolicyRequest.KIND, PolicyRequest.VERSION, body, envelope)) == "pydantic"


@pytest.mark.parametrize("extra", [1, {1: 2}, "\udc80".encode("utf-8", "surrogatepass")])
def test_an_envelope_with_keys_of_its_own_goes_to_the_pydantic_path(extra: Any) -> None:
    # Even a harmless one: msgspec would skip the value unchecked, and msgpack refuses a
    # non-string map key or invalid UTF-8 anywhere (found by a differential fuzz).
    raw = _raw(PolicyRequest.KIND, PolicyRequest.VERSION, {"state": {}}, {"extra": extra})
    if isinstance(extra, bytes):
        raw = raw.replace(b"\xc4\x03" + extra, b"\xa3" + extra)  # as a str: invalid UTF-8
    assert _agree(PolicyRequest, raw) == "pydantic"
    if extra == 1:
        assert decode(raw, expect=PolicyRequest)[1] == PolicyRequest()


def test_trailing_bytes_a_missing_envelope_field_and_oversize_payloads_take_the_pydantic_path() -> None:
    good = _raw(PolicyRequest.KIND, PolicyRequest.VERSION, {"state": {}})
    codec = codec_for(PolicyRequest)
    assert codec.decode(good) is not None
    assert codec.decode(good + b"\x00") is None
    with pytest.raises(DecodeError, match="malformed"):
        decode(good + b"\x00", expect=PolicyRequest)
    no_corr = msgpack.packb({"kind": PolicyRequest.KIND, "v": 2, "src": "t", "seq": 1, "ts_ns": 1, "data": {}})
    assert codec.decode(no_corr) is None
    with pytest.raises(DecodeError, match="not_envelope"):
        decode(no_corr, expect=PolicyRequest)
    huge = _raw(PolicyReply.KIND, PolicyReply.VERSION, {"pad": "x" * (8 * 1024 * 1024)})
    assert codec_for(PolicyReply).decode(huge) is None
    with pytest.raises(DecodeError, match="too_large"):
        decode(huge, expect=PolicyReply)


def test_another_version_of_the_kind_is_left_to_the_pydantic_path() -> None:
    raw = _raw(PolicyRequest.KIND, 1, {"state": {}})
    assert codec_for(PolicyRequest).decode(raw) is None
    with pytest.raises(DecodeError, match="unsupported_version"):
        decode(raw, expect=PolicyRequest)


def test_a_model_the_codec_cannot_translate_or_that_is_not_registered_is_not_compiled(monkeypatch) -> None:
    class _AnyList(Message):
        KIND, VERSION = "test.any_list", 1
        items: list = Field(default_factory=list, max_length=3)

    class _MaybeNan(Message):
        KIND, VERSION = "test.maybe_nan", 1
        model_config = {"allow_inf_nan": True}
        x: float

    class _Plain(Message):
        KIND, VERSION = "test.plain", 1
        x: float = Field(ge=0.0)
        n: int = Field(default=2, ge=0, le=10)
        y: float = 0.0  # no bounds: finite only, as Message's config says

    assert "not the registered model" in why_not_compiled(_Plain)
    monkeypatch.setattr(compiled, "_CODECS", {})
    for model in (_AnyList, _MaybeNan, _Plain):
        monkeypatch.setitem(base._REGISTRY, (model.KIND, 1), model)
    assert why_not_compiled(_AnyList) == "items: a any field"
    assert "NaN" in why_not_compiled(_MaybeNan)
    assert why_not_compiled(_Plain) is None
    assert _agree(_Plain, _raw(_Plain.KIND, 1, {"x": 2})) == "compiled"  # an int for a float becomes 2.0
    for bad in (math.inf, -math.inf, math.nan):
        assert _agree(_Plain, _raw(_Plain.KIND, 1, {"x": bad})) == "pydantic"
        assert _agree(_Plain, _raw(_Plain.KIND, 1, {"x": 1.0, "y": bad})) == "pydantic"
    assert _agree(_Plain, _raw(_Plain.KIND, 1, {"x": 1.0, "y": -1e308})) == "compiled"
    assert _agree(_Plain, _raw(_Plain.KIND, 1, {"x": 1.0, "n": 3.0})) == "pydantic"  # pydantic coerces 3.0
    assert decode(_raw(_Plain.KIND, 1, {"x": 1.0, "n": 3.0}), expect=_Plain)[1].n == 3


def test_msgpack_oddities_get_the_same_answer_from_both_paths() -> None:
    base = {"kind": PolicyRequest.KIND, "v": PolicyRequest.VERSION, "src": "t", "seq": 1, "ts_ns": 1, "corr": None}
    good = msgpack.packb({**base, "data": {"user_id": "ab", "state": {}}}, use_bin_type=True)
    odd = {
        "invalid UTF-8": good.replace(b"\xa2ab", b"\xa2\xff\xfe"),
        "an ext type": msgpack.packb({**base, "data": {"user_id": msgpack.ExtType(5, b"xx")}}),
        "a timestamp": msgpack.packb({**base, "data": {"user_id": msgpack.Timestamp(1, 0)}}),
        "bin for str": msgpack.packb({**base, "data": {"user_id": b"ab"}}, use_bin_type=True),
        "str for bin (old spec)": msgpack.packb({**base, "data": {"user_id": b"ab"}}, use_bin_type=False),
    }
    answers = {name: _agree(PolicyRequest, raw) for name, raw in odd.items()}
    assert answers["invalid UTF-8"] == answers["an ext type"] == answers["a timestamp"] == "pydantic"
    # Single-precision floats are read as the same Python float by both.
    hr = next(m for m in EXAMPLES if m.KIND == "physio.heart_rate")
    raw = msgpack.packb({**base, "kind": hr.KIND, "v": hr.VERSION, "data": hr.model_dump()}, use_single_float=True)
    assert _agree(type(hr), raw) == "compiled"


def test_input_that_is_not_msgpack_or_nests_deeply_is_a_decode_error_not_a_crash() -> None:
    with pytest.raises(DecodeError, match="malformed"):
        decode("not bytes", expect=PolicyRequest)  # type: ignore[arg-type]
    deep = b"\x91" * 100_000 + b"\xc0"  # a list in a list ... 100,000 deep (msgpack refuses past 1,023)
    head = {"kind": PolicyRequest.KIND, "v": PolicyRequest.VERSION, "src": "t", "seq": 1, "ts_ns": 1, "corr": None}
    pairs = b"".join(msgpack.packb(k) + msgpack.packb(v) for k, v in head.items())
    in_a_field = b"\x87" + pairs + msgpack.packb("data") + b"\x81" + msgpack.packb("state") + deep
    in_an_extra_key = b"\x88" + pairs + msgpack.packb("data") + b"\x80" + msgpack.packb("extra") + deep
    for raw in (in_a_field, in_an_extra_key):
        assert codec_for(PolicyRequest).decode(raw) is None
        with pytest.raises(DecodeError, match="malformed"):
            decode(raw, expect=PolicyRequest)


def test_an_envelope_argument_msgspec_will_not_pack_is_packed_as_before() -> None:
    class Name(str):
        pass

    raw = encode(PolicyRequest(), src=Name("svc"), seq=1, ts_ns=5)
    assert raw == msgpack.packb({"kind": PolicyRequest.KIND, "v": PolicyRequest.VERSION, "src": "svc", "seq": 1,
                                 "ts_ns": 5, "corr": None, "data": {"user_id": None, "state": {}}}, use_bin_type=True)


def test_what_msgspec_would_check_differently_is_not_compiled_and_both_bounds_of_a_side_are_kept(monkeypatch) -> None:
    from typing import Annotated

    from pydantic import model_serializer

    from common.messages.fields import Count

    class _MinMap(Message):
        KIND, VERSION = "test.min_map", 1
        d: dict[str, int] = Field(min_length=2, max_length=4)  # duplicate keys merge before pydantic counts

    class _Serialised(Message):
        KIND, VERSION = "test.serialised", 1
        s: str = Field(max_length=8)

        @model_serializer
        def _upper(self) -> dict:
            return {"s": self.s.upper()}

    class _MutableDefault(Message):
        KIND, VERSION = "test.mutable_default", 1
        xs: list[int] = Field(default=[1], max_length=4)

    class _Positive(Message):
        KIND, VERSION = "test.positive", 1
        n: Annotated[Count, Field(gt=0)]  # pydantic keeps ge=0 and gt=0

    monkeypatch.setattr(compiled, "_CODECS", {})
    for model in (_MinMap, _Serialised, _MutableDefault, _Positive):
        monkeypatch.setitem(base._REGISTRY, (model.KIND, 1), model)
    assert "minimum length" in why_not_compiled(_MinMap)
    assert "serialization" in why_not_compiled(_Serialised)
    assert why_not_compiled(_MutableDefault)
    assert codec_for(_MutableDefault) is None and decode(encode(_MutableDefault(), src="t", seq=1),
                                                         expect=_MutableDefault)[1].xs == [1]
    assert encode(_Serialised(s="abc"), src="t", seq=1, ts_ns=1).endswith(b"\xa3ABC")
    assert why_not_compiled(_Positive) is None
    assert _agree(_Positive, _raw(_Positive.KIND, 1, {"n": 0})) == "pydantic"
    assert _agree(_Positive, _raw(_Positive.KIND, 1, {"n": 1})) == "compiled"
