"""The bus contract: every kind round-trips, bad payloads are rejected with a reason, schemas are pinned."""

from __future__ import annotations

import math
import random

import msgpack
import pytest

from common.messages import DecodeError, decode, encode, registry
from common.messages.schema import render, snapshot_path
from common.messages.physio import HeartRate
from common.messages.system import Echo
from common.messages.vision import CardEvent
from tests.contract.examples import EXAMPLES

_KINDS = sorted(registry())


def test_every_registered_kind_has_an_example() -> None:
    assert sorted((m.KIND, m.VERSION) for m in EXAMPLES) == _KINDS


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: m.KIND)
def test_every_kind_round_trips_through_the_envelope(msg) -> None:
    raw = encode(msg, src="test", seq=7, corr="c-1", ts_ns=123)
    env, back = decode(raw, expect=type(msg))
    assert back == msg
    assert (env.kind, env.v, env.src, env.seq, env.ts_ns, env.corr) == (msg.KIND, msg.VERSION, "test", 7, 123, "c-1")


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: m.KIND)
def test_every_kind_is_plain_msgpack_of_native_types(msg) -> None:
    obj = msgpack.unpackb(encode(msg, src="t", seq=1))
    assert set(obj) == {"kind", "v", "src", "seq", "ts_ns", "corr", "data"}

    def native(x) -> bool:
        if isinstance(x, dict):
            return all(isinstance(k, str) and native(v) for k, v in x.items())
        if isinstance(x, list):
            return all(native(v) for v in x)
        return x is None or isinstance(x, (bool, int, float, str, bytes))

    assert native(obj)


@pytest.mark.parametrize("kind,version", _KINDS)
def test_the_schema_of_every_kind_matches_its_committed_snapshot(kind: str, version: int) -> None:
    path = snapshot_path(kind, version)
    assert path.exists(), f"no snapshot for {kind} v{version}: run python -m common.messages.schema --write"
    assert path.read_text() == render(kind, version), (
        f"{kind} v{version} changed: bump its VERSION (unless you only added an optional field), then "
        "python -m common.messages.schema --write"
    )


def _env(kind="system.echo", v=Echo.VERSION, data=None, **over):
    obj = {"kind": kind, "v": v, "src": "t", "seq": 1, "ts_ns": 1, "corr": None, "data": data or {"n": 1}}
    obj.update(over)
    return msgpack.packb(obj)


@pytest.mark.parametrize(
    "raw,reason",
    [
        (b"", "malformed"),
        (b"\xc1", "malformed"),
        (encode(Echo(n=1, body=b"abc" * 30), src="t", seq=1)[:-5], "malformed"),
        (encode(Echo(n=1), src="t", seq=1) + b"\x00", "malformed"),
        (msgpack.packb("just a string"), "not_envelope"),
        (msgpack.packb({"kind": "system.echo"}), "not_envelope"),
        (_env(v="1"), "not_envelope"),
        (_env(data=[1]), "not_envelope"),
        (_env(kind="no.such_kind"), "unknown_kind"),
        (_env(v=Echo.VERSION + 97), "unsupported_version"),
        (_env(data={"n": "one"}), "invalid"),
        (_env(data={"n": 1, "extra": True}), "invalid"),
        (b"\x00" * (9 * 1024 * 1024), "too_large"),
    ],
    ids=["empty", "reserved-byte", "truncated", "trailing-bytes", "string", "missing-fields", "version-str",
         "data-list", "unknown-kind", "unknown-version", "wrong-type", "extra-field", "huge"],
)
def test_bad_payloads_are_rejected_with_a_reason(raw: bytes, reason: str) -> None:
    with pytest.raises(DecodeError) as exc:
        decode(raw)
    assert exc.value.reason == reason
    assert str(exc.value)


def test_a_message_of_another_kind_is_rejected_as_wrong_kind() -> None:
    with pytest.raises(DecodeError) as exc:
        decode(encode(Echo(n=1), src="t", seq=1), expect=CardEvent)
    assert exc.value.reason == "wrong_kind"


def test_nan_and_infinity_never_pass_validation() -> None:
    data = {"t_ns": 1, "bpm": math.nan, "valid": True}
    with pytest.raises(DecodeError) as exc:
        decode(_env(kind="physio.heart_rate", v=HeartRate.VERSION, data=data))
    assert exc.value.reason == "invalid" and "bpm" in str(exc.value)


def test_random_bytes_never_raise_anything_but_decode_error() -> None:
    rng = random.Random(5)
    for _ in range(2000):
        raw = bytes(rng.randrange(256) for _ in range(rng.randrange(1, 64)))
        try:
            decode(raw)
        except DecodeError:
            pass
