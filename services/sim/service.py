"""The simulated world: plays the person, publishes what the sensors would pick up."""

from __future__ import annotations

import logging
import random
from dataclasses import asdict

from common import topics
from common.clock import WorldClock
from common.game import Board, cell_index, cell_name
from common.messages.actuation import ActionStatus
from common.messages.base import Envelope
from common.messages.deliberation import GameEvent
from common.messages.sim import PersonAct as PersonActMsg
from common.messages.sim import PersonTruth, RawHeartRate, WorldBoard
from common.service import Service, on
from common.sim import PersonAct, RobotAct, SimulatedPerson, load_profile
from services.sim.config import SimConfig

log = logging.getLogger(__name__)


class SimService(Service):
    """One seeded simulated person, a fresh deal per game."""

    name = "sim"
    config_class = SimConfig
    outputs = (topics.SIM_BOARD, topics.SIM_ACTS, topics.SIM_HEART_RATE, topics.SIM_TRUTH)
    watches = ("vision", "speech")
    """The services that see the board: shown it again whenever one (re)appears."""

    config: SimConfig

    def configure(self) -> None:
        """Load the person's profile (an unknown profile fails here, before any I/O)."""
        self.settings = self.config.sim
        self.clock = WorldClock(self.config.common.time_scale)
        self.profile = load_profile(self.settings.profile)
        self.rng = random.Random(self.config.common.seed)
        self.board = Board.deal(self.rng)
        # Before the first game the person only sits there: their heart rate is measured.
        self.person = SimulatedPerson(self.profile, self.board.copy(), random.Random(self.rng.getrandbits(64)),
                                      face_names=self.settings.face_names)
        self.playing = False
        self.occluded: list[int] = []
        self._step_timer: object | None = None
        self._last_truth: str | None = None
        self._hearing: str | None = None  # the command whose line the person hears now
        self.games = 0

    def backends(self) -> dict[str, str]:
        """The person profile in play."""
        return {"profile": self.settings.profile}

    def on_start(self) -> None:
        """Start the sensor clocks."""
        self.every(self.clock.wall_delay(1.0 / self.settings.hr_rate_hz), self._heart_rate)
        self.every(self.clock.wall_delay(self.settings.truth_period_s), lambda: self._truth(force=True))
        if self.settings.board_period_s is not None:
            self.every(self.clock.wall_delay(self.settings.board_period_s), self._publish_board)
        self._publish_board()

    # -- the game ------------------------------------------------------------------------------
    @on(topics.DELIB_GAME)
    def game(self, msg: GameEvent, env: Envelope) -> None:
        """A game starts (fresh deal, the person sits down to play) or ends."""
        if msg.event == "started":
            self.games += 1
            self.board = Board.deal(self.rng)
            self.person = SimulatedPerson(self.profile, self.board, random.Random(self.rng.getrandbits(64)),
                                          start_time=self.clock.world_s(), face_names=self.settings.face_names)
            self.playing = True
            self._hearing = None
            self.occluded = []
            self._publish_board()
            self._schedule()
            log.info("game %d: person %s sits down", self.games, self.profile.name)
        else:
            self.playing = False
            if self._step_timer is not None:
                self._step_timer.cancel()  # type: ignore[attr-defined]

    @on(topics.ACTUATION_ACTIONS)
    def robot_action(self, st: ActionStatus, env: Envelope) -> None:
        """The person sees and hears the robot start a behaviour, and stop it if it is cut short."""
        if not self.playing:
            return
        if st.status != "started":
            if st.command_id == self._hearing:
                self._hearing = None
                if st.status in ("interrupted", "failed"):  # the robot went silent before the line's end
                    self.person.robot_stopped(self.clock.world_s())
                    self._step()
            return
        self._hearing = st.command_id
        names = self.settings.face_names
        params = st.params
        cell = st.cell
        if cell is None and isinstance(params.get("cell"), str):
            try:
                cell = cell_index(str(params["cell"]))
            except ValueError:
                cell = None
        face_name = st.face or (params.get("card") if isinstance(params.get("card"), str) else None)
        face = names.index(face_name) if face_name in names else None
        act = RobotAct(st.behaviour, cell=cell, face=face, text=st.utterance,
                       intent=str(params["intent"]) if "intent" in params else None)
        self.person.hear(act, self.clock.world_s(), st.duration_s or 0.0)
        self._step()

    def _schedule(self) -> None:
        if self._step_timer is not None:
            self._step_timer.cancel()  # type: ignore[attr-defined]
            self._step_timer = None
        due = self.person.next_due() if self.playing else None
        if due is not None:
            self._step_timer = self.call_later(self.clock.wall_delay(max(0.0, due - self.clock.world_s())), self._step)

    def _step(self) -> None:
        if not self.playing:
            return
        for act in self.person.step(self.clock.world_s()):
            self._publish_act(act)
        self._truth()
        self._schedule()

    def _publish_act(self, act: PersonAct) -> None:
        t_ns = self.clock.wall_ns(act.t)
        if act.kind == "move" and act.move is not None:
            move = asdict(act.move)
            self.publish(topics.SIM_ACTS, PersonActMsg(t_ns=t_ns, act="move", move=_plain(move)))
            cells = [move["cell"]] if "cell" in move else list(move["cells"])
            self.occluded = cells
            self._publish_board()
            self.call_later(self.clock.wall_delay(self.settings.hand_s), self._hand_away)
        elif act.utterance is not None:
            u = act.utterance
            slots: dict[str, str | int] = {}
            if "cell" in u.slots:
                slots["cell"] = cell_name(int(u.slots["cell"]))
            if "card" in u.slots:
                slots["card"] = self.settings.face_names[int(u.slots["card"])]
            self.publish(topics.SIM_ACTS, PersonActMsg(t_ns=t_ns, act="say", intent=u.intent, slots=slots, text=u.text))

    def _hand_away(self) -> None:
        self.occluded = []
        self._publish_board()

    def on_peer(self, service: str, alive: bool) -> None:
        """A camera sees the table all the time: a vision (or speech) process that has just
        (re)started is shown the board at once, not at its next change (a finished game's board
        never changes again, so a vision restarted late in a game would never see it end)."""
        if alive:
            self._publish_board()

    def _publish_board(self) -> None:
        self.publish(
            topics.SIM_BOARD,
            WorldBoard(t_ns=self.clock.wall_ns(self.clock.world_s()), faces=list(self.board.faces),
                       face_names=self.settings.face_names, states=[s.value for s in self.board.states],
                       occluded=list(self.occluded)),
        )

    # -- sensors -------------------------------------------------------------------------------
    def _heart_rate(self) -> None:
        now = self.clock.world_s()
        bpm = self.person.heart_rate(now)
        self.publish(topics.SIM_HEART_RATE, RawHeartRate(t_ns=self.clock.wall_ns(now), bpm=bpm, contact=bpm is not None))

    def _truth(self, force: bool = False) -> None:
        now = self.clock.world_s()
        state = self.person.true_state(now)
        if force or state != self._last_truth:
            self._last_truth = state
            self.publish(topics.SIM_TRUTH, PersonTruth(t_ns=self.clock.wall_ns(now), user_state=state,
                                                       stress=self.person.stress_at(now),
                                                       excitement=self.person.excitement_at(now)))


def _plain(d: dict) -> dict:
    return {k: (list(v) if isinstance(v, tuple) else v) for k, v in d.items()}
