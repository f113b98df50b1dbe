"""Out-of-bounds mutations of a message, generated from its JSON Schema.

For one message (its example's data) every field, at every depth, is pushed just outside the
bound its schema declares: a number to NaN, below its minimum ("negative") and above its
maximum ("huge"), a string, bytes, list or map one past its maximum length ("huge"), a map key
one character too long. One field per mutation, so that each bound is tested on its own (a
message with every field wrong at once is rejected as soon as one field has a bound).

A field whose schema declares no bound for a mutation is reported by :func:`unbounded` instead;
the contract tests require that list to be empty. Lists are explored through their first item
only (every item has the same schema); a field whose example value is nil is explored through a
minimal valid value of its non-nil type.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import Any

from common.messages.base import Message

HOWS = ("nan", "negative", "huge")


@dataclass(frozen=True)
class Mutation:
    """One field of one message pushed out of its bounds.

    Attributes:
        how: ``nan``, ``negative`` or ``huge``.
        path: The steps to the field in the message's ``data`` (keys and list indexes).
        data: The whole ``data`` map with that one field mutated.
        bound: What the schema says (for the test's messages), e.g. ``maximum 1.0``.
    """

    how: str
    path: tuple[str | int, ...]
    data: dict[str, Any]
    bound: str

    @property
    def name(self) -> str:
        """``how:field.path`` (for ids and figures)."""
        return f"{self.how}:{'.'.join(str(p) for p in self.path) or '(root)'}"


_Found = tuple[str, tuple[str | int, ...], Any, str]


class _Walker:
    def __init__(self, model: type[Message]) -> None:
        self.schema = model.model_json_schema(mode="validation")
        self.defs = self.schema.get("$defs", {})
        self.missing: list[str] = []

    def resolve(self, node: dict[str, Any]) -> dict[str, Any]:
        while "$ref" in node:
            node = self.defs[node["$ref"].rsplit("/", 1)[-1]]
        return node

    def branch(self, node: dict[str, Any], value: Any) -> dict[str, Any] | None:
        """The schema that applies to ``value`` (for a union: the branch of its type)."""
        node = self.resolve(node)
        if "anyOf" not in node:
            return node
        branches = [self.resolve(b) for b in node["anyOf"]]
        branches = [b for b in branches if b.get("type") != "null"]
        if value is not None:
            for b in branches:
                if _type_fits(b, value):
                    return b
        return branches[0] if branches else None

    def sample(self, node: dict[str, Any]) -> Any:
        """A minimal valid value of ``node``."""
        s = self.branch(node, None)
        if s is None:
            return None
        if "const" in s:
            return s["const"]
        if "enum" in s:
            return s["enum"][0]
        t = s.get("type")
        if t in ("integer", "number"):
            low = s.get("minimum", s.get("exclusiveMinimum", 0))
            value = min(max(low, 0), s.get("maximum", math.inf))
            if "exclusiveMinimum" in s and value <= low:
                value = low + 1
            return int(value) if t == "integer" else float(value)
        if t == "string":
            n = s.get("minLength", 0)
            return b"x" * n if s.get("format") == "binary" else "x" * n
        if t == "boolean":
            return False
        if t == "array":
            return [self.sample(s.get("items", {}))] * s.get("minItems", 0)
        if t == "object":
            return {k: self.sample(v) for k, v in s.get("properties", {}).items() if k in s.get("required", ())}
        return None

    def walk(self, node: dict[str, Any], value: Any, where: str, seen: frozenset[str] = frozenset()) -> list[_Found]:
        """Mutations of this node: ``(how, path below it, its replacement, bound)``.

        For a union, the branch of ``value``'s type is explored with ``value`` and every other
        branch with a minimal value of its own (a recursive type only on its first visit).
        """
        ref = node.get("$ref", "").rsplit("/", 1)[-1]
        out: list[_Found] = []
        resolved = self.resolve(node)
        if "anyOf" in resolved and ref not in seen:
            inner = seen | {ref} if ref else seen
            here = self.branch(node, value)
            for b in resolved["anyOf"]:
                rb = self.resolve(b)
                if rb is not here and rb.get("type") != "null":
                    out.extend(self.walk(b, self.sample(b), where, inner))
            seen = inner
        elif ref:
            seen = seen | {ref}
        return out + self._walk_one(node, value, where, seen)

    def _walk_one(self, node: dict[str, Any], value: Any, where: str, seen: frozenset[str]) -> list[_Found]:
        s = self.branch(node, value)
        if s is None or "const" in s or "enum" in s or s.get("type") in ("boolean", "null"):
            return []
        if value is None:
            value = self.sample(s)
        t = s.get("type")
        out: list[_Found] = []
        if t in ("integer", "number"):
            out.append(("nan", (), math.nan, "finite"))
            low = s.get("minimum", s.get("exclusiveMinimum"))
            high = s.get("maximum", s.get("exclusiveMaximum"))
            if low is None:
                self.missing.append(f"{where}: no minimum")
            else:
                below = (low - 1 if "minimum" in s else low) if t == "integer" else low - max(1.0, abs(low))
                out.append(("negative", (), below, f"minimum {low}"))
            if high is None:
                self.missing.append(f"{where}: no maximum")
            else:
                above = (high + 1 if "maximum" in s else high) if t == "integer" else high + max(1.0, abs(high))
                out.append(("huge", (), above, f"maximum {high}"))
        elif t == "string":
            if "maxLength" not in s:
                self.missing.append(f"{where}: no maxLength")
            else:
                n = s["maxLength"] + 1
                out.append(("huge", (), b"x" * n if s.get("format") == "binary" else "x" * n, f"maxLength {n - 1}"))
        elif t == "array":
            items = s.get("items", {})
            first = value[0] if value else self.sample(items)
            if "maxItems" not in s:
                self.missing.append(f"{where}: no maxItems")
            else:
                out.append(("huge", (), [first] * (s["maxItems"] + 1), f"maxItems {s['maxItems']}"))
            # Every item has the same schema: explore the first (or a new one in an empty list).
            for how, sub, new, bound in self.walk(items, first, f"{where}.0", seen):
                out.append((how, (0, *sub), [new, *value[1:]], bound))
        elif t == "object":
            props = s.get("properties", {})
            for k, sub_schema in props.items():
                for how, sub, new, bound in self.walk(sub_schema, value.get(k), f"{where}.{k}".lstrip("."), seen):
                    out.append((how, (k, *sub), {**value, k: new}, bound))
            extra = s.get("additionalProperties")
            if isinstance(extra, dict):
                some = self.sample(extra)
                if "maxProperties" not in s:
                    self.missing.append(f"{where}: no maxProperties")
                else:
                    n = s["maxProperties"] + 1
                    out.append(("huge", (), {f"k{i}": some for i in range(n)}, f"maxProperties {n - 1}"))
                names = s.get("propertyNames", {})
                if "maxLength" not in names:
                    self.missing.append(f"{where}: keys have no maxLength")
                else:
                    out.append(("huge", ("{key}",), {**value, "k" * (names["maxLength"] + 1): some},
                                f"key maxLength {names['maxLength']}"))
                others = {k: v for k, v in value.items() if k not in props} or {"k": some}
                for k, v in others.items():
                    for how, sub, new, bound in self.walk(extra, v, f"{where}.{k}".lstrip("."), seen):
                        out.append((how, (k, *sub), {**value, k: new}, bound))
        return out


def _type_fits(schema: dict[str, Any], value: Any) -> bool:
    if "const" in schema:
        return value == schema["const"]
    if "enum" in schema:
        return value in schema["enum"]
    return {
        "boolean": isinstance(value, bool),
        "integer": isinstance(value, int) and not isinstance(value, bool),
        "number": isinstance(value, (int, float)) and not isinstance(value, bool),
        "string": isinstance(value, (str, bytes)),
        "array": isinstance(value, list),
        "object": isinstance(value, dict),
    }.get(schema.get("type", ""), False)


def mutations(msg: Message) -> list[Mutation]:
    """Every out-of-bounds mutation of ``msg``, one field at a time."""
    w = _Walker(type(msg))
    found = w.walk(w.schema, msg.model_dump(mode="python"), "")
    return [Mutation(how, path, data, bound) for how, path, data, bound in found]


def unbounded(msg: Message) -> list[str]:
    """The fields of ``msg``'s model (explored through ``msg``) whose schema declares no bound."""
    w = _Walker(type(msg))
    w.walk(w.schema, msg.model_dump(mode="python"), "")
    return w.missing
