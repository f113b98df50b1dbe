"""Deliberation: games, user state, the robot's decisions and its behaviour commands."""

from __future__ import annotations

from typing import Literal

from pydantic import Field

from common.messages.base import Message, register
from common.messages.fields import (
    MAX_UTTERANCE_CHARS,  # re-exported: the actuation limit is checked against it
    CellIndex,
    Count,
    Name,
    PlainMap,
    Real,
    Reason,
    Slots,
    Text,
    Values,
)

UserStateName = Literal["excited", "pleased", "neutral", "stressed", "unknown"]
Emotion = Literal["happy", "neutral", "sad"]
MAX_PATH_NODES = 32
"""Most task-graph nodes on a policy reply's path (the graph is a few levels deep)."""
MAX_USERS = 100_000
"""Most people in one ``users`` reply."""


@register
class GameRequest(Message):
    """Start or stop a game, or ask for the current one (the ``game`` queryable).

    v1: initial.
    """

    KIND = "deliberation.game_request"
    VERSION = 1

    op: Literal["start", "stop", "state"]
    user_id: str | None = Field(default=None, min_length=1, max_length=64)


@register
class GameReply(Message):
    """The answer to a :class:`GameRequest`.

    v1: initial. v2: ``game_id`` at most 64 characters, ``message`` 2,000.
    """

    KIND = "deliberation.game_reply"
    VERSION = 2

    ok: bool
    game_id: Name | None = None
    active: bool = False
    message: Text = ""


@register
class GameEvent(Message):
    """A game started or ended (reliable). Sensor services re-take per-game baselines on start.

    v1: initial. v2: ids at most 64 characters, ``reason`` 256, ``stats`` plain values with every
    string, list and map bounded.
    """

    KIND = "deliberation.game"
    VERSION = 2

    event: Literal["started", "ended"]
    game_id: Name
    user_id: Name
    reason: Reason = ""
    stats: PlainMap = Field(default_factory=dict)


@register
class UserState(Message):
    """The fused user state (paper Table 1) after an interaction.

    v1: initial. v2: ``game_id`` at most 64 characters.
    """

    KIND = "deliberation.user_state"
    VERSION = 2

    game_id: Name
    state: UserStateName
    arousal: Literal["high", "low", "unknown"]
    last_round_matched: bool | None
    source: Literal["physio+performance", "performance_only"]


@register
class BehaviourCommand(Message):
    """A behaviour for actuation to perform: speech, expression, gesture (reliable).

    v1: initial. v2: ``game_id`` and ``face`` at most 64 characters, ``params`` at most 256
    entries of short strings or integers.
    """

    KIND = "deliberation.behaviour"
    VERSION = 2

    command_id: str = Field(min_length=1, max_length=64)
    game_id: Name
    behaviour: str = Field(min_length=1, max_length=64)
    utterance: str = Field(min_length=1, max_length=MAX_UTTERANCE_CHARS)
    emotion: Emotion
    gesture: str = Field(default="none", max_length=32)
    cell: CellIndex | None = None
    face: Name | None = None
    params: Slots = Field(default_factory=dict)
    urgent: bool = False


@register
class StopCommand(Message):
    """Halt the robot at once (top priority), or cut one behaviour short.

    Without ``command_id`` it is the emergency stop: the voice stops, the robot holds where it
    is, and the queue is dropped. With it, only that command is ended (cut short if it is being
    performed, dropped if it waits), the robot returns to rest, and what follows it still runs;
    a command that has already ended is left alone.

    v1: initial. v2: ``reason`` at most 256 characters; ``command_id`` added (optional).
    """

    KIND = "deliberation.stop"
    VERSION = 2

    reason: Reason = ""
    command_id: str | None = Field(default=None, min_length=1, max_length=64)


@register
class Decision(Message):
    """Why the robot did what it did: the trigger, the state seen, the policy's choice.

    v1: initial. v2: names at most 64 characters, ``interaction`` and ``update_seq`` non-negative
    64-bit integers, ``reward`` and ``values`` finite within +-1e9, at most 256 values.
    """

    KIND = "deliberation.decision"
    VERSION = 2

    game_id: Name
    interaction: Count
    trigger: Name
    behaviour: Name
    emotion: Emotion
    user_state: UserStateName
    policy: Name
    explored: bool = False
    reward: Real | None = None
    values: Values = Field(default_factory=dict)
    update_seq: Count | None = None
    """The person's learned-state sequence number committed before this decision was acted on."""


@register
class PolicyRequest(Message):
    """Ask what the robot would do for a person in a state (the ``policy`` queryable).

    ``state`` names the task's observation variables: ``human_act`` (flip, flip_back, remove,
    ask_recall, ask_identify, ask_localise, ask_help, idle, none), ``face_up`` (0-2), ``match``
    (0/1), ``answer_known`` (0/1), ``user_state`` (excited, pleased, neutral, stressed) and
    ``last_robot`` (a primitive name or ``start``); missing ones take neutral defaults.

    v1: initial. v2: ``state`` at most 256 entries of short strings or integers.
    """

    KIND = "deliberation.policy_request"
    VERSION = 2

    user_id: str | None = Field(default=None, min_length=1, max_length=64)
    state: Slots = Field(default_factory=dict)


@register
class PolicyReply(Message):
    """The chosen behaviour for a person and state, the robot's emotion, and the values behind it.

    v1: initial. v2: names at most 64 characters, ``path`` at most 32 nodes, ``values`` finite
    within +-1e9, at most 256 of them.
    """

    KIND = "deliberation.policy_reply"
    VERSION = 2

    user_id: Name | None
    policy: Name
    personal: bool
    behaviour: Name
    primitive: Name | None = None
    emotion: Emotion
    path: list[Name] = Field(default_factory=list, max_length=MAX_PATH_NODES)
    values: Values = Field(default_factory=dict)


@register
class UsersRequest(Message):
    """List, export, reset or delete the people deliberation has learned about (``users``).

    v1: initial.
    """

    KIND = "deliberation.users_request"
    VERSION = 1

    op: Literal["list", "export", "reset", "delete"]
    user_id: str | None = Field(default=None, min_length=1, max_length=64)


@register
class UsersReply(Message):
    """The answer to a :class:`UsersRequest`.

    v1: initial. v2: ``users`` at most 100,000 maps and ``export`` a map, both of plain values
    with every string, list and map bounded; ``message`` at most 2,000 characters.
    """

    KIND = "deliberation.users_reply"
    VERSION = 2

    ok: bool
    users: list[PlainMap] = Field(default_factory=list, max_length=MAX_USERS)
    export: PlainMap | None = None
    message: Text = ""
