"""One robot's deliberation: its game, the person's state, and what the robot does next.

Every action of the person is an *interaction* (paper §7): a card turned over (the two cards of
a round count as one, unless the second does not follow within ``second_card_wait_s``), cards
turned back, a pair taken away, a request, or a long silence. The policy answers each; a
behaviour then runs until actuation reports it ended (temporal abstraction), and whatever the
policy learned from the step is committed to the store before the robot acts on it.

The user state a round's reaction is chosen on is judged once the heart has had time to respond
to the outcome: the reaction is held for ``outcome_settle_s`` while a heart rate is coming in
(:func:`~services.deliberation.user_state.reaction_delay_s`), or until a heart-rate sample reads
high (``outcome_settle_on_high``: the heart has responded), and chosen at once if the person
acts first (before their act is handled, on the board as the round left it), if the sensor is
lost meanwhile, or if there is no heart rate at all. If their act is what the round asks of
them (the cards turned back after a mismatch, the pair taken after a match), the act's
situation answers both (``Situation.after_round``), so the robot never asks for what was just
done. A game that ends meanwhile drops it, as it drops a situation queued behind a behaviour:
the closing line answers the last pair.

What the person does while a behaviour runs waits for it to end, except when it is what a
running instruction asks (:data:`~services.deliberation.user_state.CARRIED_OUT_BY`): then the
instruction is cut short and the act answered at once.
"""

from __future__ import annotations

import dataclasses
import logging
import time
import uuid
from typing import TYPE_CHECKING, Any

from common import topics
from common.game import N_CELLS
from common.messages.actuation import ActionStatus
from common.messages.deliberation import BehaviourCommand, Decision, GameEvent, GameReply, StopCommand, UserState
from common.messages.physio import HeartRate, SensorState
from common.messages.speech import Utterance
from common.messages.vision import CardEvent
from common.service import ServeError
from services.deliberation.arousal_model import estimator_or_rule
from services.deliberation.clarification import Clarifier, Request
from services.deliberation.game_view import GameView
from services.deliberation.policy import Choice, Situation
from services.deliberation.session import GameSession
from services.deliberation.user_state import CARRIED_OUT_BY, FOLLOW_UP, HeldReaction, fuse, reaction_delay_s
from services.deliberation.vocabulary import compose

if TYPE_CHECKING:
    from services.deliberation.service import DeliberationService

log = logging.getLogger(__name__)

FIXED_TRIGGERS = ("game_start", "game_over", "clarify")
GUEST = "guest"


def guest_of(robot: str) -> str:
    """The user id of whoever plays ``robot`` without a name: each robot's guest has values of
    its own, so two anonymous games at once never learn into (or roll back) one set of values.
    Robot ids cannot contain ``@``, so no robot's guest is another's, and a start naming an id
    that begins ``guest@`` is refused, so no person's values are a guest's."""
    return f"{GUEST}@{robot}"


_REQUEST_ACTS = {"recall": "ask_recall", "identify": "ask_identify", "localise": "ask_localise", "help": "ask_help"}


class RobotBrain:
    """Deliberation for one robot (one key prefix, one person at a time)."""

    def __init__(self, host: DeliberationService, robot: str) -> None:
        """Args:
        host: The service (bus, timers, policy, store).
        robot: The robot id this brain serves.
        """
        self.host = host
        self.robot = robot
        self.settings = host.settings
        self.game: GameSession | None = None
        self.arousal = "unknown"
        self.rise_bpm: float | None = None  # heart rate over the baseline (stage 2's graded relief)
        self.sensor_lost = False
        self.last_primitive: str | None = None
        self._idle_timer: Any = None
        self._watchdog: Any = None
        self._orphaned: str | None = None  # a command actuation will never end (it died, or was gone)
        self._actuation_gone = False  # seen going away, not seen back (never seen counts as there)
        self._second_card: Any = None
        self._settle_timer: Any = None
        self._held = HeldReaction(self.settings.outcome_settle_on_high)
        self._closing_said = False
        self.resume_failed: str | None = None  # why the game saved before a restart was not resumed
        # The arousal estimator (deliberation.arousal); a parameter file it cannot use leaves
        # the rule in charge, and status says why.
        self.arousal_model, self.arousal_model_note = estimator_or_rule(self.settings.arousal)
        if self.arousal_model_note:
            log.error("%s: %s", robot, self.arousal_model_note)

    # -- state ---------------------------------------------------------------------------------
    def notes(self) -> list[str]:
        """Status remarks for this robot."""
        prefix = "" if self.robot == self.host.robot else f"{self.robot}: "
        alive = {s: self.host.peers_alive.get(self.host.peer_key(s, self.robot), False) for s in self.host.watches}
        notes = [f"{prefix}{s} is gone" for s, ok in alive.items() if not ok]
        if self.arousal_model_note:
            notes.append(f"{prefix}{self.arousal_model_note}")
        if not alive.get("physio") or self.sensor_lost:
            notes.append(f"{prefix}user state from performance only (no heart rate)")
        if self.game is not None:
            notes.append(f"{prefix}game {self.game.game_id} {self.game.phase} with {self.game.user_id}")
        if self.resume_failed:
            notes.append(f"{prefix}{self.resume_failed}")
        return notes

    def snapshot(self) -> dict[str, Any]:
        """The game in progress as plain data (stored with every update, to resume after a crash)."""
        g = self.game
        assert g is not None
        v = g.view
        return {"game_id": g.game_id, "user_id": g.user_id, "phase": g.phase, "interactions": g.interactions,
                "helps": g.helps, "clarifications": g.clarifications, "user_state": g.user_state,
                "last_primitive": self.last_primitive, "held": self._held.trigger,
                "pending": _waiting(g.pending) if g.pending is not None else None,
                "view": {"states": v.states, "known": {str(k): f for k, f in v.known.items()},
                         "pairs_found": v.pairs_found, "mismatches": v.mismatches, "rounds": v.rounds,
                         "last_round_matched": v.last_round_matched, "flipped": v.flipped,
                         "settled": sorted(v.settled), "last_round": v.last_round}}

    def resume(self, snap: dict[str, Any]) -> None:
        """Carry on a game that a previous run of the process left unfinished.

        Raises:
            ValueError: ``snap`` is not a game :meth:`snapshot` wrote (nothing is changed then).
        """
        try:
            v = snap["view"]
            view = GameView(states=[str(s) for s in v["states"]], known={int(k): str(f) for k, f in v["known"].items()},
                            pairs_found=int(v["pairs_found"]), mismatches=int(v["mismatches"]),
                            rounds=int(v["rounds"]), last_round_matched=v["last_round_matched"],
                            flipped=[int(c) for c in v["flipped"]], settled={int(c) for c in v.get("settled", [])},
                            last_round=[int(c) for c in v.get("last_round", [])])
            if len(view.states) != N_CELLS:
                raise ValueError(f"{len(view.states)} cells, not {N_CELLS}")
            game = GameSession(str(snap["game_id"]), str(snap["user_id"]), Clarifier(self.settings.clarification),
                               self.host.clock.world_s(), view=view, phase="playing",
                               interactions=int(snap["interactions"]), helps=int(snap["helps"]),
                               clarifications=int(snap["clarifications"]), user_state=str(snap["user_state"]))
            held = snap.get("held")
            pending = snap.get("pending")
            waiting = _unwaiting(pending) if pending is not None else None
            if held is not None and held not in FOLLOW_UP:
                raise ValueError(f"held reaction {held!r}")
        except (KeyError, TypeError, ValueError, AttributeError) as exc:
            raise ValueError(f"not a saved game this version can resume ({type(exc).__name__}: {exc})") from None
        record = self.host.store.load(game.user_id)
        self.game = game
        self.last_primitive = snap.get("last_primitive")
        self.arousal_model.start_game(self.host.clock.world_s())
        self.host.policy_begin(self.robot, self.game.user_id, record, last_primitive=self.last_primitive)
        log.info("%s: resumed game %s with %s after a restart", self.robot, self.game.game_id, self.game.user_id)
        if self.game.interactions == 0:  # killed between storing the game and greeting: greet now
            self.game.phase = "greeting"
            self._perform(Choice("greet"), trigger="game_start")
            return
        if view.is_over:  # killed during the closing line: finish the game rather than wait forever
            self.game.phase, self.game.end_reason = "closing", "all pairs found"
            self._perform(Choice("close"), trigger="game_over")
            return
        # What was waiting when the process died: the round's reaction (its wait starts again,
        # the heart has not been watched meanwhile) and the situation queued behind a behaviour
        # (a question above all), judged on the board as it is now.
        if held is not None:
            self._hold(held)
        if waiting is not None:
            self._submit(self._make_situation(*waiting))
        self._arm_idle()

    # -- game lifecycle ------------------------------------------------------------------------
    def request(self, op: str, user_id: str | None) -> GameReply:
        """Start, stop or inspect the game."""
        g = self.game
        if op == "state":
            return GameReply(ok=True, game_id=g.game_id if g else None, active=g is not None,
                             message=g.phase if g else "idle")
        if op == "stop":
            if g is None:
                return GameReply(ok=False, message="no game is running")
            busy = g.busy
            self._end_game("stopped by request", completed=False)
            if busy is not None:  # the robot stops talking with the game (and goes back to rest)
                self.host.publish(topics.DELIB_STOP, StopCommand(reason="the game was stopped", command_id=busy))
            return GameReply(ok=True, game_id=g.game_id, message="stopped")
        if g is not None:
            raise ServeError("busy", f"game {g.game_id} is already running on {self.robot}")
        user = user_id or guest_of(self.robot)
        record = self.host.store.load(user)  # first: a store that fails leaves no game half begun
        game_id = uuid.uuid4().hex[:12]
        self.game = GameSession(game_id, user, Clarifier(self.settings.clarification), self.host.clock.world_s())
        self.last_primitive = None
        self._closing_said = False
        self.arousal_model.start_game(self.host.clock.world_s())
        self.host.policy_begin(self.robot, user, record)
        try:
            self._save_game()  # stored before it is announced: a kill from here on resumes it
        except Exception:
            self._abandon_start()
            raise
        self.host.publish(topics.DELIB_GAME, GameEvent(event="started", game_id=game_id, user_id=user))
        log.info("%s: game %s started", self.robot, game_id)
        try:
            self._perform(Choice("greet"), trigger="game_start")  # commits the game before the greeting
        except Exception as exc:
            self._abandon_start()
            self._forget_stored_game(user if record is None else None)
            self.host.publish(topics.DELIB_GAME, GameEvent(event="ended", game_id=game_id, user_id=user,
                                                           reason=f"could not begin: {type(exc).__name__}"))
            raise
        return GameReply(ok=True, game_id=game_id, active=True, message="started")

    def _end_game(self, reason: str, completed: bool) -> None:
        g = self.game
        if g is None:
            return
        updates = self.host.policy_end(self.robot, completed)
        try:
            # The last values, the counters and the end of the stored game: one transaction, so
            # a crash cannot bring back a game that ended (nor count it twice).
            self.host.commit(g.user_id, updates, {"games": 1, "games_completed": int(completed)}, None, end=True)
        except Exception:
            self.host.policy_rollback(self.robot)  # the game goes on as stored; ending can be asked again
            raise
        self._cancel(("_idle_timer", "_second_card", "_watchdog", "_settle_timer"))
        self._held.drop()
        self.host.publish(topics.DELIB_GAME, GameEvent(event="ended", game_id=g.game_id, user_id=g.user_id,
                                                       reason=reason, stats=g.stats(self.host.clock.world_s())))
        log.info("%s: game %s ended: %s", self.robot, g.game_id, reason)
        self.game = None

    # -- inputs --------------------------------------------------------------------------------
    def card_event(self, ev: CardEvent) -> None:
        """The person moved a card."""
        g = self.game
        if g is None:
            return
        held = self._take_held()  # the person acted first: react to the round on the board it left
        after_round = None
        if held is not None and FOLLOW_UP.get(held.trigger) == ev.event:
            # They did what the round asks (turned the cards back, took the pair) before the robot
            # reacted: one reaction, to the board they left, knowing the round, rather than one
            # to the round's board (which may tell them to do what they just did) and another.
            after_round, held = held.trigger, None
        outcome = g.view.apply(ev)
        self._person_acted()
        self._cancel(("_second_card",))
        if g.phase != "playing":
            return
        if g.view.is_over:
            g.phase, g.pending = "closing", None
            g.end_reason = "all pairs found"
            # "Please take the pair" as the last pair is taken: the closing line cuts it short.
            self._perform(Choice("close"), trigger="game_over", urgent=self._carried_out("removed"))
            return
        if ev.event == "card_flipped_up" and self._carried_out("card_up"):
            self._cut_short()  # "turn over a card" to someone who just did; what they did comes next
        if held is not None:
            self._submit(held)
        if outcome is not None:
            self.arousal_model.outcome(self.host.clock.world_s(), outcome == "matched")
            self._update_user_state()
            trigger = f"round_{outcome}"
            if not self._hold(trigger):
                self._situation(trigger, human_act="flip")
        elif ev.event == "card_flipped_up" and len(g.view.face_up) == 1:
            self._second_card = self.host.call_later(
                self.host.clock.wall_delay(self.settings.second_card_wait_s), self._one_up)
        elif ev.event == "cards_flipped_back":
            self._situation("flipped_back", human_act="flip_back", after_round=after_round)
        elif ev.event == "pair_removed":
            self._situation("removed", human_act="remove", after_round=after_round)

    def board(self, cells: list) -> None:
        """A board snapshot: catch up on anything the events missed."""
        g = self.game
        if g is None or g.phase != "playing" or not g.view.sync(cells):
            return
        if g.view.is_over:
            g.phase, g.pending = "closing", None
            g.end_reason = "all pairs found"
            self._cancel(("_settle_timer",))
            self._held.drop()
            if g.busy is None:
                self._perform(Choice("close"), trigger="game_over")

    def _one_up(self) -> None:
        g = self.game
        if g is not None and g.phase == "playing" and len(g.view.face_up) == 1:
            self._situation("one_up", human_act="flip")

    def utterance(self, utt: Utterance) -> None:
        """The person said something: clarify it, then act on it."""
        g = self.game
        if g is None or g.phase != "playing":
            return
        if g.clarifier.awaiting_answer and _answers(utt) and g.question_ns is not None and utt.start_ns < g.question_ns:
            # Begun before the robot began to ask: the tail of what they were saying (a sentence
            # split by a pause), not an answer to a question about its start.
            self.host.counters["answers_before_question"] += 1
            log.info("%s: a %s begun before the question was asked is not its answer", self.robot,
                     utt.hypotheses[0].intent)
            return
        held = self._take_held()
        if held is not None:
            self._submit(held)
        self._person_acted()
        outcome = g.clarifier.on_utterance(utt)
        if outcome.kind == "act" and outcome.request is not None:
            if outcome.request.intent in _REQUEST_ACTS:
                g.helps += 1
            self._situation("request", outcome.request, human_act=_REQUEST_ACTS.get(outcome.request.intent, "none"))
        elif outcome.kind == "confirm" and outcome.request is not None:
            g.clarifications += 1
            words = " ".join(_words_of(utt, outcome.request))
            self._perform(Choice("clarify.confirm"), trigger="clarify", request=outcome.request, words=words)
        elif outcome.kind == "repeat":
            g.clarifications += 1
            self._perform(Choice("clarify.repeat"), trigger="clarify")

    def heart_rate(self, hr: HeartRate) -> None:
        """Keep the latest arousal reading, and follow the person's state as it changes."""
        # The configured estimator; ``rule`` passes physio's reading on (unknown when invalid).
        self.arousal = self.arousal_model.sample(self.host.clock.world_s(), hr.valid, hr.delta_bpm, hr.arousal)
        self.rise_bpm = hr.delta_bpm if hr.valid else None  # None too until the baseline is ready
        g = self.game
        if g is not None and g.phase == "playing":
            self._refresh_user_state()
            if self._held.responded(self.arousal if self._have_hr() else "unknown"):
                self._settled()  # the heart has responded to the round: no need to wait longer

    def sensor_state(self, msg: SensorState) -> None:
        """Follow the heart-rate sensor's health."""
        if msg.state == "lost":
            self.sensor_lost = True
            self.rise_bpm = None
            self._settled()  # waiting no longer helps: react now, on performance alone
        elif msg.state in ("recovered", "baseline_ready"):
            self.sensor_lost = False

    def action(self, st: ActionStatus) -> None:
        """Temporal abstraction: the robot is free again once its behaviour has ended."""
        g = self.game
        if g is not None and st.status == "started" and st.command_id == g.question:
            g.question_ns = st.t_ns  # the question's audio began: answers come after it
        if g is None or st.command_id != g.busy:
            return
        if st.status == "started":
            # Now its real length is known: a long line is not given up while it is being said.
            self._arm_watchdog(st.command_id, (st.duration_s or 0.0) + self.settings.action_watchdog_s)
            return
        if st.status in ("failed", "rejected"):
            self.host.counters[f"actions_{st.status}"] += 1
            log.warning("%s: %s %s: %s", self.robot, st.command_id, st.status, st.error or "no reason given")
            if st.command_id == g.question:
                g.clarifier.reset()  # not (all) said: there is no question for the person to answer
                g.question = None
        g.busy = None
        self._orphaned = None
        self._cancel(("_watchdog",))
        self._after_behaviour()

    def actuation_changed(self, alive: bool) -> None:
        """Actuation went away or came back: a line it had when it died will never end, so it is
        given up as soon as there is an actuation to say the next one."""
        self._actuation_gone = not alive
        g = self.game
        if g is None or g.busy is None:
            return
        if not alive:
            self._orphaned = g.busy
        elif self._orphaned == g.busy:
            self._action_lost(g.busy, "actuation was restarted")

    def _after_behaviour(self) -> None:
        g = self.game
        if g is None:
            return
        if g.phase == "closing" and g.interactions and not self._closing_said:
            self._perform(Choice("close"), trigger="game_over")
            return
        if g.phase == "greeting":
            g.phase = "playing"
            self._situation("start")
        elif g.phase == "closing":
            self._end_game(g.end_reason or "all pairs found", completed=g.view.is_over)
            return
        elif g.pending is not None:
            s, g.pending = g.pending, None
            self._decide(s)
        self._arm_idle()

    # -- deciding ------------------------------------------------------------------------------
    def _person_acted(self) -> None:
        if self.game is not None:
            self.game.idle_repeats = 0
            self._arm_idle()

    def _arm_idle(self) -> None:
        self._cancel(("_idle_timer",))
        self._idle_timer = self.host.call_later(self.host.clock.wall_delay(self.settings.idle_timeout_s), self._on_idle)

    def _cancel(self, names: tuple[str, ...]) -> None:
        for name in names:
            timer = getattr(self, name)
            if timer is not None:
                timer.cancel()
                setattr(self, name, None)

    def _on_idle(self) -> None:
        g = self.game
        if g is None or g.phase != "playing":
            return
        if g.busy is None and not g.clarifier.awaiting_answer:
            self._situation("idle", human_act="idle")
            g.idle_repeats += 1
        elif g.clarifier.awaiting_answer:
            g.clarifier.reset()
        self._arm_idle()

    def _have_hr(self) -> bool:
        return self.host.peers_alive.get(self.host.peer_key("physio", self.robot), False) and not self.sensor_lost

    def _refresh_user_state(self) -> None:
        g = self.game
        assert g is not None
        if fuse(self.arousal if self._have_hr() else "unknown", g.view.last_round_matched,
                self.settings.user_state) != g.user_state:
            self._update_user_state()

    def _hold(self, trigger: str) -> bool:
        """Hold a round's reaction for the heart to respond (False: react at once); kept with the game."""
        delay = reaction_delay_s(self.settings.outcome_settle_s, self._have_hr())
        if not self._held.hold(trigger, self.host.clock.world_s(), delay):
            return False
        self._settle_timer = self.host.call_later(self.host.clock.wall_delay(delay), self._settled)
        self._save_game()
        return True

    def _save_game(self) -> None:
        """Commit the game as it is (what waits included), so a restart carries on from here."""
        g = self.game
        assert g is not None
        self.host.commit(g.user_id, [], {}, self.snapshot())

    def _abandon_start(self) -> None:
        """The game being started never began (the store failed): the robot stays free for the next."""
        self.game = None
        self.host.policy_abandon(self.robot)

    def _forget_stored_game(self, new_person: str | None) -> None:
        """Clear the stored game of a start that failed after it was stored, and the person if
        that start made them (best effort: the store has just failed; a game left there is
        resumed after a restart, and can be stopped)."""
        try:
            if new_person is not None:
                self.host.store.delete(new_person)  # their row and the game with it
            else:
                self.host.store.clear_game(self.robot)
        except Exception as exc:  # noqa: BLE001 - the start's own failure is the one to report
            log.warning("%s: the failed start's stored game could not be cleared: %s", self.robot, exc)

    def _take_held(self) -> Situation | None:
        """The held round reaction as a situation, judged now (None if nothing is held)."""
        self._cancel(("_settle_timer",))
        trigger = self._held.take()
        g = self.game
        if trigger is None or g is None or g.phase != "playing":
            return None
        self._refresh_user_state()
        return self._make_situation(trigger, human_act="flip")

    def _settled(self) -> None:
        """The heart has had time to respond to the round (or its reading is gone): react."""
        s = self._take_held()  # cancels the timer too, when called before it fires
        if s is not None:
            self._submit(s)

    def _update_user_state(self) -> str:
        g = self.game
        assert g is not None
        have_hr = self._have_hr()
        arousal = self.arousal if have_hr else "unknown"
        g.user_state = fuse(arousal, g.view.last_round_matched, self.settings.user_state)
        self.host.publish(topics.DELIB_USER_STATE, UserState(
            game_id=g.game_id, state=g.user_state, arousal=arousal,  # type: ignore[arg-type]
            last_round_matched=g.view.last_round_matched,
            source="physio+performance" if have_hr else "performance_only"))
        return g.user_state

    def _answer_known(self, request: Request | None) -> bool:
        g = self.game
        assert g is not None
        view = g.view
        if request is None:
            return False
        if request.intent == "recall":
            from common.game import cell_index

            try:
                return cell_index(request.slot("cell") or "") in view.known
            except ValueError:
                return False
        if request.intent == "localise":
            face = request.slot("card") or (view.known.get(view.face_up[0]) if view.face_up else None)
            return bool(face) and any(c not in view.face_up for c in view.cells_of(face))
        return True

    def _situation(self, trigger: str, request: Request | None = None, human_act: str = "none",
                   after_round: str | None = None) -> None:
        self._submit(self._make_situation(trigger, request, human_act, after_round))

    def _make_situation(self, trigger: str, request: Request | None = None, human_act: str = "none",
                        after_round: str | None = None) -> Situation:
        g = self.game
        assert g is not None
        return Situation(trigger, len(g.view.face_up), g.view.face_up_match, g.user_state, request,
                         g.idle_repeats, g.view.pairs_found, human_act=human_act,
                         answer_known=self._answer_known(request), robot=self.robot, after_round=after_round)

    def _submit(self, s: Situation) -> None:
        """Decide on ``s`` now, or keep it for when the current behaviour ends."""
        g = self.game
        assert g is not None
        if g.busy is not None:
            if g.phase == "playing" and self._carried_out(s.trigger, s.after_round):
                self._overtake(s)
                return
            g.queue(s)
            self._save_game()
            return
        self._decide(s)

    def _carried_out(self, *triggers: str | None) -> bool:
        """Whether the behaviour being performed is an instruction that one of ``triggers``
        carries out (counted: the caller cuts it short)."""
        g = self.game
        if g is None or g.busy is None:
            return False
        done = CARRIED_OUT_BY.get(g.busy_behaviour or "", frozenset()).intersection(triggers)
        if done:
            self.host.counters["instructions_overtaken"] += 1
            log.info("%s: %s overtaken by %s; cut short", self.robot, g.busy_behaviour, min(done))
        return bool(done)

    def _overtake(self, s: Situation) -> None:
        """The person has done what the running instruction asks: cut it short, answer ``s`` now."""
        g = self.game
        assert g is not None
        if g.pending is not None and g.pending.trigger != "request":
            g.pending = None  # what waited behind the instruction is older than this act; a question never is
        if g.busy_trigger in FOLLOW_UP and s.after_round is None and s.trigger in ("flipped_back", "removed"):
            # The instruction was the round's reaction and the person did what it asked before
            # hearing it: this reaction answers the round too, as if they had acted first.
            s = dataclasses.replace(s, after_round=g.busy_trigger)
        if not self._decide(s, urgent=True):  # an urgent command supersedes the instruction
            self._cut_short()

    def _cut_short(self) -> None:
        """End the instruction being performed, and nothing else (not the emergency stop, which
        holds the robot where it is): the robot returns to rest, and what comes next waits for
        actuation's report, as after any behaviour."""
        g = self.game
        assert g is not None and g.busy is not None
        self.host.publish(topics.DELIB_STOP, StopCommand(reason="the person has done it", command_id=g.busy))
        g.busy_behaviour = None  # ending: nothing more can cut it short

    def _decide(self, s: Situation, urgent: bool = False) -> bool:
        """Choose and perform the behaviour for ``s``; False if the policy chose to do nothing."""
        # The heart rate as the behaviour starts (a queued situation waited for the robot):
        # the learned policy measures the relief a behaviour brings from it.
        s = dataclasses.replace(s, arousal_rise_bpm=self.rise_bpm if self._have_hr() else None,
                                world_s=self.host.clock.world_s())
        untaught = s.request is not None and s.request.intent not in _REQUEST_ACTS
        choice = self.host.rule.choose(s) if untaught else self.host.policy.choose(s)
        if choice is None:
            return False
        try:
            self._perform(choice, trigger=s.trigger, request=s.request, situation=s, urgent=urgent)
        except Exception:
            if not untaught:
                self.host.policy_rollback(self.robot)  # not acted on, not stored: not learned either
            raise
        return True

    def _perform(self, choice: Choice, trigger: str, request: Request | None = None, words: str = "",
                 situation: Situation | None = None, urgent: bool = False) -> None:
        g = self.game
        assert g is not None
        repeated = trigger == "idle" and (situation.idle_repeats if situation else 0) > 0
        undo = (g.interactions, self.last_primitive, self._closing_said, g.emotion.state, g.emotion.transitions)
        emotion = g.emotion.next(g.user_state, choice.behaviour, after_match=trigger == "round_matched",
                                 repeated_after_wait=repeated or choice.behaviour == "instruct.reengage")
        composed = compose(choice.behaviour, g.view, self.host.rng, request, words, choice.variant)
        g.interactions += 1
        if choice.behaviour == "close":
            self._closing_said = True
        if choice.primitive is not None:
            self.last_primitive = choice.primitive
        # Commit what was learned (and the game) before acting on it: nothing acted on is lost,
        # and nothing the store refused is acted on or kept.
        try:
            seq = self.host.commit(g.user_id, list(choice.updates), {"interactions": 1}, self.snapshot())
        except Exception:
            g.interactions, self.last_primitive, self._closing_said, g.emotion.state, g.emotion.transitions = undo
            raise
        self.arousal_model.robot_act(self.host.clock.world_s(), choice.behaviour)
        command_id = f"{g.game_id}-{g.interactions}"
        g.busy, g.busy_behaviour, g.busy_trigger = command_id, choice.behaviour, trigger
        if choice.behaviour == "clarify.confirm":
            g.question, g.question_ns = command_id, time.time_ns()  # until actuation says when it began
        policy = "fixed" if trigger in FIXED_TRIGGERS else (
            "rule" if request is not None and request.intent not in _REQUEST_ACTS else self.host.policy.name)
        self.host.publish(topics.DELIB_DECISION, Decision(
            game_id=g.game_id, interaction=g.interactions, trigger=trigger, behaviour=choice.behaviour,
            emotion=emotion, user_state=g.user_state, policy=policy,  # type: ignore[arg-type]
            explored=choice.explored, reward=choice.reward, values=choice.values, update_seq=seq))
        self.host.publish(topics.DELIB_BEHAVIOUR, BehaviourCommand(
            command_id=command_id, game_id=g.game_id, behaviour=choice.behaviour, utterance=composed.text,
            emotion=emotion, gesture=composed.gesture, cell=composed.cell, face=composed.face,
            params=composed.params, urgent=urgent))
        # Sent while actuation is gone, it will never be said: given up when actuation appears.
        self._orphaned = command_id if self._actuation_gone else None
        self._arm_watchdog(command_id, self.settings.action_watchdog_s)

    def _arm_watchdog(self, command_id: str, world_s: float) -> None:
        self._cancel(("_watchdog",))
        self._watchdog = self.host.call_later(self.host.clock.wall_delay(world_s),
                                              lambda cid=command_id: self._action_lost(cid))

    def _action_lost(self, command_id: str, why: str = "no end reported") -> None:
        g = self.game
        if g is not None and g.busy == command_id:
            self.host.counters["actions_lost"] += 1
            log.warning("%s: %s for %s; going on without it", self.robot, why, command_id)
            g.busy = None
            self._orphaned = None
            self._cancel(("_watchdog",))
            self._after_behaviour()


def _answers(utt: Utterance) -> bool:
    """Whether ``utt`` is a clear yes or no (what could answer a confirmation question)."""
    return not utt.rejected and bool(utt.hypotheses) and utt.hypotheses[0].intent in ("yes", "no")


def _words_of(utt: Utterance, request: Request) -> list[str]:
    for h in utt.hypotheses:
        if Request.of(h).same_meaning(request):
            return h.words
    return [request.intent]


def _waiting(s: Situation) -> dict[str, Any]:
    """What of a waiting situation a restart needs (the rest is read from the game then)."""
    r = s.request
    return {"trigger": s.trigger, "human_act": s.human_act, "after_round": s.after_round,
            "request": None if r is None else {"intent": r.intent, "slots": [list(kv) for kv in r.slots],
                                               "confidence": r.confidence}}


def _unwaiting(data: dict[str, Any]) -> tuple[str, Request | None, str, str | None]:
    """:func:`_waiting`'s data back as ``_make_situation``'s arguments."""
    r = data["request"]
    request = None if r is None else Request(str(r["intent"]), tuple((str(k), str(v)) for k, v in r["slots"]),
                                             float(r["confidence"]))
    after = data["after_round"]
    return str(data["trigger"]), request, str(data["human_act"]), None if after is None else str(after)
