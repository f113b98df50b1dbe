"""Every field of every message kind is bounded, and every bound is enforced on decode.

The bounds are read from each kind's JSON Schema (the committed snapshots); the mutations that
break them one field at a time come from :mod:`tests.contract.mutations`.
"""

from __future__ import annotations

import msgpack
import pytest
from pydantic import Field

from common.messages import DecodeError, decode
from common.messages.base import Message
from common.messages.fields import Real
from tests.contract.examples import EXAMPLES
from tests.contract.mutations import mutations, unbounded


def _raw(msg: Message, data: dict) -> bytes:
    return msgpack.packb({"kind": msg.KIND, "v": msg.VERSION, "src": "t", "seq": 1, "ts_ns": 1, "corr": None,
                          "data": data})


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: m.KIND)
def test_every_field_of_every_kind_has_a_bound(msg: Message) -> None:
    assert unbounded(msg) == [], f"{msg.KIND}: give these fields a bound (common/messages/fields.py)"


@pytest.mark.parametrize("msg", EXAMPLES, ids=lambda m: m.KIND)
def test_every_field_pushed_out_of_its_bounds_is_rejected_naming_the_field(msg: Message) -> None:
    accepted, unnamed = [], []
    for m in mutations(msg):
        try:
            decode(_raw(msg, m.data), expect=type(msg))
        except DecodeError as exc:
            assert exc.reason == "invalid", (m.name, str(exc))
            field = str(m.path[0])
            named = [str(p) for p in m.path if isinstance(p, str) and p != "{key}"]
            if not exc.detail.startswith(f"{msg.KIND} v{msg.VERSION}: {field}") or named[-1] not in exc.detail:
                unnamed.append((m.name, exc.detail))
        else:
            accepted.append((m.name, m.bound))
    assert accepted == [], f"{msg.KIND}: out-of-bounds values accepted"
    assert unnamed == [], f"{msg.KIND}: rejections that do not name the field"


def test_the_mutations_reach_every_kind_with_fields() -> None:
    counts = {m.KIND: len(mutations(m)) for m in EXAMPLES}
    assert all(n > 0 for k, n in counts.items() if k != "system.status_request"), counts
    assert sum(counts.values()) > 300


class _Loose(Message):
    """Not registered: a model with the kinds of fields the bounds test must catch."""

    KIND = "test.loose"
    VERSION = 1

    x: float
    n: int
    s: str
    items: list[int]
    names: dict[str, int]


class _Signed(Message):
    KIND = "test.signed"
    VERSION = 1

    delta: Real
    level: float = Field(ge=-5.0, le=5.0)


def test_a_field_without_a_bound_is_reported() -> None:
    found = unbounded(_Loose(x=1.0, n=1, s="a", items=[1], names={"a": 1}))
    assert {f.split(":")[0] for f in found} == {"x", "n", "s", "items", "items.0", "names", "names.a"}
    assert "names: keys have no maxLength" in found


def test_negative_mutations_go_below_the_minimum_even_where_negative_values_are_valid() -> None:
    got = {(m.how, m.path): m.data[m.path[0]] for m in mutations(_Signed(delta=-3.0, level=-1.0))}
    assert got[("negative", ("delta",))] < -1e9 and got[("huge", ("delta",))] > 1e9
    assert got[("negative", ("level",))] < -5.0 and got[("huge", ("level",))] > 5.0
    # A valid negative value is not a mutation: the model accepts it.
    assert _Signed.model_validate({"delta": -1e8, "level": -5.0})
