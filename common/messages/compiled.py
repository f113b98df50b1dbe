"""A compiled codec for the message models: msgspec types derived from each model's own schema.

:func:`common.messages.base.decode` and :func:`~common.messages.base.encode` try this first. A
message model whose pydantic schema uses only plain, bounded fields (strings, integers, finite
floats, booleans, bytes, literals, optionals, unions, lists and maps of those) is translated,
bound for bound, into a msgspec struct; msgspec then unpacks and checks a whole envelope in one
pass of C, where the pydantic path unpacks it with msgpack, checks the envelope in Python and
validates the data with pydantic-core. Hot, a policy request decodes in 2.5 µs against 5.1 µs and
a reply encodes in 0.9 µs against 3.0 µs; on a cold core, in place, it saves more (a policy
query, `docs/benchmarks.md`, "deliberation").

Two rules keep it exactly as strict as the pydantic path:

- **It only ever accepts.** A payload it does not decode, for any reason (out of bounds, a
  value pydantic would convert and msgspec not, such as 3.0 for an integer, another version,
  trailing bytes, an envelope with keys of its own, whose values msgspec would skip unchecked),
  goes to the pydantic path, which accepts it or names what is wrong as it always has. So every
  error is still pydantic's.
- **What it cannot translate, it does not compile.** A model with a validator function or a
  serializer, an alias, a nested model, a computed field, a map with a minimum length (msgspec
  counts a duplicate key twice), an option in its validation config (pydantic-core's) other
  than ``allow_inf_nan`` and ``extra`` (which must be ``forbid``; ``frozen`` is the class's and
  kept), or any schema key not handled below, has no compiled form and always takes the
  pydantic path.

``tests/contract/test_compiled_codec.py`` checks, for every compiled kind's example and every
out-of-bounds mutation of it, and for a seeded fuzz of type swaps, that the two paths agree: the
same message, the same envelope, the same bytes.

A decoded message is a true instance of its model, built without validating again. It differs
from a validated one in one respect only: ``model_fields_set`` holds every field (nothing in
Brian reads it).
"""

from __future__ import annotations

import sys
from typing import Annotated, Any, Literal, Optional, Union

import msgspec

from common.messages.base import (
    MAX_CORR_CHARS,
    MAX_PAYLOAD_BYTES,
    MAX_SRC_CHARS,
    Envelope,
    Message,
    lookup,
)

_MAX_FLOAT = sys.float_info.max
_CONFIG_KEYS = frozenset({"title", "allow_inf_nan", "extra_fields_behavior"})
_MODEL_KEYS = frozenset({"type", "cls", "config", "custom_init", "metadata", "ref", "root_model", "schema"})
_setattr = object.__setattr__


class NotCompilable(Exception):
    """A model (or one of its fields) uses something the compiled codec does not translate."""


def _known(schema: dict[str, Any], allowed: set[str]) -> None:
    extra = set(schema) - allowed - {"type", "metadata"}
    if extra:
        raise NotCompilable(f"{schema['type']} schema keys {sorted(extra)}")


def _meta(**bounds: Any) -> Any:
    given = {k: v for k, v in bounds.items() if v is not None}
    # pydantic may hold both bounds of a side (``Annotated[Count, Field(gt=0)]`` is ge=0 and gt=0);
    # msgspec takes one: keep the tighter.
    if "ge" in given and "gt" in given:
        del given["ge" if given["gt"] >= given["ge"] else "gt"]
    if "le" in given and "lt" in given:
        del given["le" if given["lt"] <= given["le"] else "lt"]
    return msgspec.Meta(**given) if given else None


def _annotated(base: Any, meta: Any) -> Any:
    return base if meta is None else Annotated[base, meta]


def _field_type(schema: dict[str, Any], allow_inf_nan: bool) -> Any:
    """The msgspec type that accepts exactly (or less than) what ``schema`` accepts."""
    t = schema["type"]
    if t in ("str", "bytes"):
        _known(schema, {"min_length", "max_length", "strict"})
        return _annotated(str if t == "str" else bytes,
                          _meta(min_length=schema.get("min_length"), max_length=schema.get("max_length")))
    if t == "int":
        _known(schema, {"ge", "le", "gt", "lt", "strict"})
        return _annotated(int, _meta(**{k: schema.get(k) for k in ("ge", "le", "gt", "lt")}))
    if t == "float":
        _known(schema, {"ge", "le", "gt", "lt", "allow_inf_nan"})
        if schema.get("allow_inf_nan", allow_inf_nan):
            raise NotCompilable("a float that may be NaN or infinite")
        bounds = {k: schema.get(k) for k in ("ge", "le", "gt", "lt")}
        # Finite only: msgspec refuses NaN against any bound, and infinity against a finite one.
        if bounds["ge"] is None and bounds["gt"] is None:
            bounds["ge"] = -_MAX_FLOAT
        if bounds["le"] is None and bounds["lt"] is None:
            bounds["le"] = _MAX_FLOAT
        return Annotated[float, _meta(**bounds)]
    if t == "bool":
        _known(schema, {"strict"})
        return bool
    if t == "literal":
        _known(schema, {"expected"})
        expected = schema["expected"]
        if not expected or any(type(v) not in (str, int) for v in expected):
            raise NotCompilable("a literal that is not strings and integers")
        return Literal[tuple(expected)]
    if t == "nullable":
        _known(schema, {"schema"})
        return Optional[_field_type(schema["schema"], allow_inf_nan)]
    if t == "list":
        _known(schema, {"items_schema", "min_length", "max_length", "strict"})
        if "items_schema" not in schema:
            raise NotCompilable("a list of anything")
        return _annotated(list[_field_type(schema["items_schema"], allow_inf_nan)],  # type: ignore[misc]
                          _meta(min_length=schema.get("min_length"), max_length=schema.get("max_length")))
    if t == "dict":
        _known(schema, {"keys_schema", "values_schema", "min_length", "max_length", "strict"})
        if "keys_schema" not in schema or "values_schema" not in schema:
            raise NotCompilable("a map of anything")
        if schema.get("min_length"):  # msgspec counts pairs on the wire, pydantic keys after duplicates merge
            raise NotCompilable("a map with a minimum length")
        keys = _field_type(schema["keys_schema"], allow_inf_nan)
        values = _field_type(schema["values_schema"], allow_inf_nan)
        return _annotated(dict[keys, values], _meta(max_length=schema.get("max_length")))  # type: ignore[valid-type]
    if t == "union":
        _known(schema, {"choices"})
        choices = [c[0] if isinstance(c, tuple) else c for c in schema["choices"]]
        return Union[tuple(_field_type(c, allow_inf_nan) for c in choices)]
    raise NotCompilable(f"a {t} field")


def _struct_for(model: type[Message]) -> type[msgspec.Struct]:
    """The msgspec struct of ``model``'s data, field for field and bound for bound."""
    if lookup(model.KIND, model.VERSION) is not model:  # the pydantic path decodes only registered kinds
        raise NotCompilable(f"{model.__name__} is not the registered model of {model.KIND!r} v{model.VERSION}")
    schema = model.__pydantic_core_schema__
    if schema.get("type") != "model" or schema.get("custom_init") or schema.get("root_model"):
        raise NotCompilable(f"a {schema.get('type')} schema (recursive types such as free JSON-like values, "
                            "a validator, a custom init or a root model)")
    if set(schema) - _MODEL_KEYS:  # a model serializer, a post-init hook
        raise NotCompilable(f"model schema keys {sorted(set(schema) - _MODEL_KEYS)}")
    config = schema.get("config", {})
    if set(config) - _CONFIG_KEYS or config.get("extra_fields_behavior") != "forbid":
        raise NotCompilable(f"config {sorted(set(config) - {'title'})}")
    if model.__private_attributes__:
        raise NotCompilable("private attributes")
    inner = schema["schema"]
    if inner.get("type") != "model-fields" or inner.get("computed_fields") or set(inner) - {
            "type", "fields", "model_name", "computed_fields", "metadata"}:
        raise NotCompilable(f"a {inner.get('type')} field set")
    allow_inf_nan = config.get("allow_inf_nan", True)
    fields: list[tuple[str, Any, Any]] = []
    for name, field in inner["fields"].items():
        if field.get("type") != "model-field":
            raise NotCompilable(f"{name}: a {field.get('type')}")
        _known(field, {"schema"})
        fs = field["schema"]
        default: Any = msgspec.NODEFAULT
        if fs["type"] == "default":
            _known(fs, {"schema", "default", "default_factory", "default_factory_takes_data"})
            if fs.get("default_factory_takes_data"):
                raise NotCompilable(f"{name}: a default factory that takes the data")
            default = (msgspec.field(default_factory=fs["default_factory"]) if "default_factory" in fs
                       else msgspec.field(default=fs["default"]))
            fs = fs["schema"]
        try:
            fields.append((name, _field_type(fs, allow_inf_nan), default))
        except NotCompilable as exc:
            raise NotCompilable(f"{name}: {exc}") from None
    return msgspec.defstruct(f"{model.__name__}Data", fields, kw_only=True, forbid_unknown_fields=True)


class CompiledCodec:
    """The compiled decoder and encoder of one message model."""

    __slots__ = ("model", "_decoder", "_names", "_kind", "_version")

    def __init__(self, model: type[Message]) -> None:
        data = _struct_for(model)
        envelope = msgspec.defstruct(f"{model.__name__}Envelope", [
            ("kind", str), ("v", int),
            ("src", Annotated[str, msgspec.Meta(max_length=MAX_SRC_CHARS)]),
            # msgpack holds no integer above 2**64 - 1, the pydantic path's upper bound.
            ("seq", Annotated[int, msgspec.Meta(ge=0)]),
            ("ts_ns", Annotated[int, msgspec.Meta(ge=0)]),
            ("corr", Optional[Annotated[str, msgspec.Meta(max_length=MAX_CORR_CHARS)]]),
            ("data", data),
            # An envelope with keys of its own goes to the pydantic path: msgspec would skip
            # their values unchecked, where msgpack refuses a non-string map key or invalid
            # UTF-8 anywhere in the payload.
        ], forbid_unknown_fields=True)
        try:
            self._decoder = msgspec.msgpack.Decoder(envelope)
        except (TypeError, ValueError) as exc:  # a type or bound msgspec cannot express
            raise NotCompilable(str(exc)) from None
        self.model = model
        self._names = tuple(data.__struct_fields__)
        self._kind, self._version = model.KIND, model.VERSION

    def decode(self, raw: bytes) -> tuple[Envelope, Message] | None:
        """The envelope and message, or None for anything this codec does not accept."""
        if len(raw) > MAX_PAYLOAD_BYTES:
            return None
        try:
            env = self._decoder.decode(raw)
        except Exception:  # noqa: BLE001 - anything (a str, deep nesting): the pydantic path names it
            return None
        if env.kind != self._kind or env.v != self._version:
            return None
        msg = object.__new__(self.model)
        _setattr(msg, "__dict__", msgspec.structs.asdict(env.data))
        _setattr(msg, "__pydantic_fields_set__", set(self._names))
        _setattr(msg, "__pydantic_extra__", None)
        _setattr(msg, "__pydantic_private__", None)
        return Envelope(env.kind, env.v, env.src, env.seq, env.ts_ns, env.corr), msg


_ENCODER = msgspec.msgpack.Encoder()
_CODECS: dict[type[Message], CompiledCodec | None] = {}


def _compile(model: type[Message]) -> CompiledCodec | str:
    """``model``'s compiled codec, or why it has none."""
    try:
        return CompiledCodec(model)
    except NotCompilable as exc:
        return str(exc)
    except Exception as exc:  # noqa: BLE001 - msgspec refused the translation (a non-empty mutable default)
        return f"{type(exc).__name__}: {exc}"


def codec_for(model: type[Message]) -> CompiledCodec | None:
    """The compiled codec of ``model`` (made once), or None if it has none."""
    try:
        return _CODECS[model]
    except KeyError:
        pass
    made = _compile(model)
    codec = _CODECS[model] = made if isinstance(made, CompiledCodec) else None
    return codec


def why_not_compiled(model: type[Message]) -> str | None:
    """Why ``model`` has no compiled codec (None if it has one); for tests and docs."""
    made = _compile(model)
    return None if isinstance(made, CompiledCodec) else made


def encode_envelope(envelope: dict[str, Any]) -> bytes:
    """Pack an envelope whose ``data`` is a compiled model's ``__dict__`` (the same bytes as
    ``msgpack.packb(..., use_bin_type=True)``)."""
    return _ENCODER.encode(envelope)
