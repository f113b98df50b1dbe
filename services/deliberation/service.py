"""The deliberation service: user state, robot emotion, clarification and behaviour choice.

It serves one or several robots (each its own key prefix and game), holds each person's learned
values in a SQLite store, and answers ``game``, ``policy`` and ``users`` queries.
"""

from __future__ import annotations

import json
import logging
import random
from typing import Any

from common import topics
from common.clock import WorldClock
from common.messages.actuation import ActionStatus
from common.messages.base import Envelope
from common.messages.deliberation import (
    GameReply,
    GameRequest,
    PolicyReply,
    PolicyRequest,
    UsersReply,
    UsersRequest,
)
from common.messages.physio import HeartRate, SensorState
from common.messages.speech import Utterance
from common.messages.vision import BoardState, CardEvent
from common.service import ServeError, Service, on, serve
from common.topics import check_robot
from services.deliberation.brain import GUEST, RobotBrain
from services.deliberation.config import DeliberationConfig
from services.deliberation.emotion import emotion_for
from services.deliberation.learned import MaxQPolicy, Update, parse_state
from services.deliberation.policies import POLICIES
from services.deliberation.policy import RulePolicy
from services.deliberation.store import Entry, StoreError, UserStore, check_user_id

log = logging.getLogger(__name__)

class DeliberationService(Service):
    """Turns observations into behaviours, one at a time, for each robot's game."""

    name = "deliberation"
    config_class = DeliberationConfig
    outputs = (
        topics.DELIB_GAME,
        topics.DELIB_USER_STATE,
        topics.DELIB_BEHAVIOUR,
        topics.DELIB_STOP,
        topics.DELIB_DECISION,
    )
    watches = ("vision", "speech", "physio", "actuation")

    config: DeliberationConfig

    def configure(self) -> None:
        """Build the policy, the store and one brain per robot (the store opens at start)."""
        self.settings = self.config.deliberation
        self.clock = WorldClock(self.config.common.time_scale)
        self.rng = random.Random(self.config.common.seed * 7919 + 4)
        self.rule = RulePolicy()
        cls = POLICIES.load(self.settings.policy)
        if cls is MaxQPolicy:
            self.policy = MaxQPolicy(self.settings.learned, self.config.common.data_dir, self.config.common.seed)
            self.policy.load()
        else:
            self.policy = cls()
        for r in self.settings.robots:
            check_robot(r)
        path = self.settings.store_file or self.config.common.data_dir / "deliberation" / "users.sqlite3"
        self.store = UserStore(path)
        self.brains = {r: RobotBrain(self, r) for r in self.robots()}
        self._stage1_agent: Any = None
        self.graph_notes: dict[str, str] = {}

    def robots(self) -> list[str]:
        """The robots served (config ``deliberation.robots``, else the common robot)."""
        return list(self.settings.robots) or [self.robot]

    def backends(self) -> dict[str, str]:
        """The policy and the store in use."""
        return {"policy": self.settings.policy, "store": str(self.store.path)}

    def status_notes(self) -> list[str]:
        """Missing inputs, user-state source, games, per robot."""
        return [n for b in self.brains.values() for n in b.notes()] + list(self.graph_notes.values())

    def on_start(self) -> None:
        """Open the store and resume any game a previous run left unfinished."""
        self.store.open()
        for robot, brain in self.brains.items():
            self.current_robot = robot
            try:
                snap = self.store.active_game(robot)
                if snap is not None:
                    brain.resume(snap)
            except (StoreError, ValueError) as exc:
                # Its learned values are safe (they are committed apart from the game); only the
                # game in progress is lost, and a new one can start.
                brain.resume_failed = f"the game in progress before the restart could not be resumed: {exc}"
                log.error("%s: %s", robot, brain.resume_failed)

    def on_stop(self) -> None:
        """Close the store (everything acknowledged is already committed)."""
        self.store.close()

    def on_peer(self, service: str, alive: bool) -> None:
        """Log what a lost input means for the game; tell the robot's brain when actuation comes and goes."""
        if not alive and service in ("vision", "speech", "physio"):
            log.warning("%s: %s is gone; the game goes on without it", self.current_robot, service)
        if service == "actuation":
            self._brain().actuation_changed(alive)

    # -- what brains use -----------------------------------------------------------------------
    def commit(self, user_id: str, updates: list[Update], counters: dict[str, int], game: dict | None,
               *, end: bool = False) -> int:
        """Store a person's updates (and the robot's game, or with ``end`` its end) durably, in one
        transaction; returns their sequence number."""
        entries = [Entry(u.table, u.node, u.key, u.child, u.value) for u in updates]
        # The graph the values belong to, recorded with values only: a commit of counters alone
        # must not relabel values another graph learned.
        graph_hash = getattr(self.policy, "graph_hash", None) if entries else None
        where = (self.current_robot, None) if end else (self.current_robot, game) if game is not None else None
        seq = self.store.commit_update(user_id, entries, counters, graph_hash=graph_hash, game=where)
        self.counters["updates_committed"] += 1
        return seq

    def usable(self, record: Any) -> bool:
        """Whether a stored person's values belong to the policy's task graph (None: not known)."""
        mine = getattr(self.policy, "graph_hash", None)
        return record is not None and record.graph_hash in (None, mine)

    def policy_begin(self, robot: str, user_id: str, record: Any, last_primitive: str | None = None) -> None:
        """Hand the person's stored values to the policy for a new (or resumed) game.

        Values another task graph learned (a stage-1 upgrade since) are neither used nor
        overwritten: the person plays with stage 1's values and learns nothing until they are
        exported and reset.
        """
        self.graph_notes.pop(robot, None)
        if not isinstance(self.policy, MaxQPolicy):
            return
        learn = record is None or self.usable(record)
        if not learn:
            self.graph_notes[robot] = (
                f"{robot}: {user_id}'s learned values belong to task graph {record.graph_hash}, not "
                f"{self.policy.graph_hash}: playing stage 1 and learning nothing for them (export, then reset them)")
            log.error("%s", self.graph_notes[robot])
        self.policy.begin_game(robot, user_id, record.entries if record is not None and learn else None,
                               last_primitive=last_primitive, learn=learn)

    def policy_abandon(self, robot: str) -> None:
        """The game on ``robot`` never began (its start could not be stored)."""
        if isinstance(self.policy, MaxQPolicy):
            self.policy.abandon(robot)

    def policy_rollback(self, robot: str) -> None:
        """The store refused the policy's last change on ``robot``: undo it in memory too."""
        if isinstance(self.policy, MaxQPolicy):
            self.policy.rollback(robot)

    def policy_end(self, robot: str, completed: bool) -> list[Update]:
        """The policy's last updates of a game."""
        return self.policy.end_game(robot, completed) if isinstance(self.policy, MaxQPolicy) else []

    def _brain(self) -> RobotBrain:
        return self.brains[self.current_robot]

    # -- inputs --------------------------------------------------------------------------------
    @on(topics.VISION_EVENTS)
    def card_event(self, ev: CardEvent, env: Envelope) -> None:
        """The person moved a card."""
        self._brain().card_event(ev)

    @on(topics.VISION_BOARD)
    def board(self, msg: BoardState, env: Envelope) -> None:
        """A board snapshot (catches up on missed events)."""
        self._brain().board(msg.cells)

    @on(topics.SPEECH_UTTERANCES)
    def utterance(self, utt: Utterance, env: Envelope) -> None:
        """The person said something."""
        self._brain().utterance(utt)

    @on(topics.PHYSIO_HEART_RATE)
    def heart_rate(self, hr: HeartRate, env: Envelope) -> None:
        """A heart-rate sample with arousal."""
        self._brain().heart_rate(hr)

    @on(topics.PHYSIO_SENSOR)
    def sensor_state(self, msg: SensorState, env: Envelope) -> None:
        """The heart-rate sensor's health."""
        self._brain().sensor_state(msg)

    @on(topics.ACTUATION_ACTIONS)
    def action(self, st: ActionStatus, env: Envelope) -> None:
        """What the robot did."""
        self._brain().action(st)

    # -- queryables ----------------------------------------------------------------------------
    @serve(topics.DELIB_GAME_Q)
    def game_request(self, req: GameRequest, env: Envelope | None) -> GameReply:
        """Start, stop or inspect this robot's game."""
        user_id = _storable(req.user_id)
        if req.op == "start" and user_id is not None:
            if user_id.startswith(f"{GUEST}@"):
                raise ServeError("invalid", f"user id {user_id!r}: ids beginning {GUEST}@ are the robots' "
                                            "anonymous players; start without a user_id to play as the guest")
            # One person, one game: two would learn into one set of values at once. Anonymous
            # games are each robot's own guest (guest_of), so they never share values.
            elsewhere = [r for r, b in self.brains.items()
                         if r != self.current_robot and b.game is not None and b.game.user_id == user_id]
            if elsewhere:
                raise ServeError("busy", f"{user_id} is playing on {', '.join(elsewhere)}")
        return self._brain().request(req.op, user_id)

    @serve(topics.DELIB_POLICY_Q, inline=True)
    def policy_request(self, req: PolicyRequest, env: Envelope | None) -> PolicyReply:
        """What the robot would do for a person in a state, with its emotion and the values behind it."""
        obs_state = req.state  # read only
        try:
            obs = parse_state(obs_state)
        except ValueError as exc:
            raise ServeError("invalid", str(exc)) from None
        user_state = str(obs_state.get("user_state", "neutral"))
        if isinstance(self.policy, MaxQPolicy):
            agent = self.policy.cached_agent(req.user_id) if req.user_id else None
            personal = agent is not None
            if agent is None and req.user_id:
                record = self.store.load(_storable(req.user_id))
                personal = self.usable(record)
                if personal:
                    agent = self.policy.person_agent(req.user_id, record.entries)
            if agent is None:
                if self._stage1_agent is None:  # queries never learn, so one stage-1 agent serves all
                    self._stage1_agent = self.policy.person_agent(None)
                agent = self._stage1_agent
            ex = self.policy.explain(agent, obs, req.user_id if personal else None)
            behaviour, primitive, path, values = ex["behaviour"], ex["primitive"], ex["path"], ex["values"]
        else:
            from services.deliberation.task.baseline import RuleTaskPolicy
            from services.deliberation.task.spaces import PRIMITIVES

            prim = PRIMITIVES[RuleTaskPolicy().act(obs)]
            behaviour, primitive, path, values, personal = prim.behaviour, prim.name, ["rule"], {}, False
        emotion = emotion_for(user_state, after_match=obs_state.get("human_act") == "flip" and obs_state.get("match") == 1,
                              repeated_after_wait=behaviour == "instruct.reengage")
        return PolicyReply(user_id=req.user_id, policy=self.policy.name, personal=personal, behaviour=behaviour,
                           primitive=primitive, emotion=emotion, path=path, values=values)

    @serve(topics.DELIB_USERS_Q)
    def users_request(self, req: UsersRequest, env: Envelope | None) -> UsersReply:
        """List, export, reset or delete people's learned state."""
        if req.op == "list":
            return UsersReply(ok=True, users=self.store.list_users())
        if req.user_id is None:
            raise ServeError("invalid", f"{req.op} needs a user_id")
        _storable(req.user_id)
        playing = [b.robot for b in self.brains.values() if b.game and b.game.user_id == req.user_id]
        if req.op == "export":
            if self.store.load(req.user_id) is None:
                return UsersReply(ok=False, message=f"no learned state for {req.user_id}")
            return UsersReply(ok=True, export=json.loads(json.dumps(self.store.export(req.user_id))))
        if playing:
            raise ServeError("busy", f"{req.user_id} is playing on {', '.join(playing)}; stop the game first")
        done = self.store.reset(req.user_id) if req.op == "reset" else self.store.delete(req.user_id)
        if isinstance(self.policy, MaxQPolicy):
            self.policy.forget(req.user_id)
        return UsersReply(ok=done, message=f"{req.op} {req.user_id}" if done else f"no such user {req.user_id}")


def _storable(user_id: str | None) -> str | None:
    """``user_id`` (or None), refused as ``invalid`` before anything is done if the store could not keep it."""
    if user_id is not None:
        try:
            check_user_id(user_id)
        except (ValueError, TypeError) as exc:
            raise ServeError("invalid", str(exc)) from None
    return user_id
