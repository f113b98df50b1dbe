"""Canonical, hashable forms of observations and abstracted states.

The learners key their tables by abstracted states. Gymnasium environments may hand out
ints, tuples, dicts or numpy scalars and arrays, and user abstraction functions may return
any of these. Everything that becomes a table key goes through :func:`canonical_state`
first, so that keys are always built from a small closed set of types (``int``, ``float``,
``str``, ``bool``, ``None`` and tuples of these). That set is exactly what the persistence
format can write and read back unchanged.

As everywhere in Python, ``True``/``1`` and ``False``/``0`` (and ``1``/``1.0``) compare and
hash equal, so they are the same table key; an abstraction should not mix them in one slot.
"""

from __future__ import annotations

from collections.abc import Hashable, Mapping
from typing import Any

import numpy as np

__all__ = ["StateKey", "canonical_state"]

StateKey = Hashable
"""A canonical table key: ``int | float | str | bool | None`` or a tuple of keys."""

_ATOMS: frozenset[type] = frozenset({int, float, str, bool, type(None)})


def canonical_state(value: Any) -> StateKey:
    """Returns the canonical hashable form of an observation or abstracted state.

    Conversions: numpy scalars become Python scalars; tuples, lists and numpy arrays
    become tuples (element-wise canonical); mappings become a tuple of ``(key, value)``
    pairs sorted by ``str(key)``, so that key order in a dict observation does not matter.

    Args:
        value: The observation or abstracted state.

    Returns:
        A value built only from ``int``, ``float``, ``str``, ``bool``, ``None`` and tuples.

    Raises:
        TypeError: If ``value`` contains a type with no canonical form (e.g. a set or an
            arbitrary object), naming that type.
    """
    kind = type(value)
    if kind in _ATOMS:
        return value
    if kind is tuple:
        # The common case, a flat tuple of atoms, is already canonical: return it as it is
        # (every table lookup goes through here, so this is the learners' hot path).
        for item in value:
            if type(item) not in _ATOMS:
                return tuple(canonical_state(item) for item in value)
        return value
    if isinstance(value, np.generic):
        return canonical_state(value.item())
    if isinstance(value, (tuple, list)):
        return tuple(canonical_state(item) for item in value)
    if isinstance(value, np.ndarray):
        return tuple(canonical_state(item) for item in value.tolist())
    if isinstance(value, Mapping):
        items = sorted(value.items(), key=lambda item: str(item[0]))
        return tuple((canonical_state(key), canonical_state(item)) for key, item in items)
    # Subclasses of the atoms (IntEnum, StrEnum) are accepted as their base value, so
    # that keys do not depend on an enum class being importable when a file is loaded.
    for atom in (bool, int, float, str):
        if isinstance(value, atom):
            return atom(value)
    raise TypeError(
        f"cannot use a {kind.__name__!r} as a state key; abstractions must return ints, "
        "floats, strs, bools, None, or tuples/lists/dicts/numpy arrays of these"
    )
