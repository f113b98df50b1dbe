"""The simulated person: plays the memory game, talks to the robot, has a heart rate.

A pure, seeded, event-driven model. Time is world time in seconds, passed in by the caller;
nothing here reads a clock, sleeps or starts a thread. The person acts on the world's true
board only through :func:`common.game.apply_move`, so an illegal move cannot happen.

How a round goes (every duration is drawn from the profile):

1. *Think*, then flip a first card: one of a pair the person recalls, else a card they do not
   recall having seen. Before the round there may instead be an idle spell, a request for a
   break, or "I'm done"; all of them end by themselves or when the robot re-engages the person.
2. After a short gap flip a second card: the partner if the person recalls it (possibly a
   neighbouring cell by mistake), else an unseen card. If they cannot recall it, and more
   often when stressed or when they know they saw it, they ask for help instead and wait
   (bounded by a timeout) for the robot's answer, which they then use.
3. A match is removed after a short delay (sooner after ``instruct.remove_pair``); a mismatch
   is looked at, then flipped back (sooner after ``instruct.flip_back``).

Mismatches and idle confusion raise stress; a match raises excitement and eases stress;
robot behaviours ease stress according to the profile's hidden ``relief`` preferences.
"""

from __future__ import annotations

import math
import random
from collections import Counter
from collections.abc import Sequence
from dataclasses import dataclass, field
from enum import StrEnum
from typing import Literal

from common.game import (
    DEFAULT_FACE_NAMES,
    N_CELLS,
    Board,
    CellState,
    FlipBack,
    FlipUp,
    Move,
    RemovePair,
    apply_move,
)
from common.sim.acts import PersonAct, RobotAct, Utterance
from common.sim.affect import Affect, HeartRateModel
from common.sim.memory import CardMemory
from common.sim.phrases import make_utterance
from common.sim.profile import PersonProfile

UserState = Literal["excited", "pleased", "neutral", "stressed"]
"""Ground-truth user state (``paper/NOTES.md`` section 1): arousal crossed with performance."""

Activity = Literal["playing", "idle", "waiting_answer", "on_break", "stopped", "finished"]
"""What the person is doing, coarsely."""


class _Phase(StrEnum):
    ROUND = "round"  # no card up: about to flip the first card (or ask first)
    FIRST_UP = "first_up"
    PAIR_UP = "pair_up"
    IDLE = "idle"
    WAITING = "waiting"  # asked a help question, waiting for the answer
    PAUSED = "paused"  # asked for a break or said they were done
    OVER = "over"


@dataclass
class _Plan:
    t: float
    action: str
    cell: int | None = None
    utterance: Utterance | None = None
    source: str = "explore"  # how the second card was chosen: explore, memory, robot
    after_line: float | None = None  # the end of the robot's line this time was counted from
    before_line: float | None = None  # the time the line pushed back (it never comes earlier)


@dataclass(frozen=True)
class RoundRecord:
    """One completed reveal of two cards.

    Parameters:
        index: 0-based round number.
        cells: First and second cell flipped.
        t_first: World time of the first flip.
        t_second: World time of the second flip.
        matched: Whether the two cards matched.
        source: How the second card was chosen: ``"memory"`` (the person recalled it),
            ``"robot"`` (the robot pointed to it) or ``"explore"`` (a card they did not know).
    """

    index: int
    cells: tuple[int, int]
    t_first: float
    t_second: float
    matched: bool
    source: str


@dataclass(frozen=True)
class PersonStats:
    """Counters over the person's game so far.

    Parameters:
        moves: Moves applied to the board.
        rounds: Pairs of cards revealed.
        matches: Rounds that found a pair.
        mismatches: Rounds that did not.
        questions: Help questions asked (repeats excluded), by intent.
        repeats: Questions said again after ``clarify.repeat``.
        answers: Yes/no answers given, by intent.
        unanswered: Help questions that timed out.
        idle_spells: Idle spells started.
        breaks: Breaks asked for.
        stops: Times the person said they were done.
    """

    moves: int
    rounds: int
    matches: int
    mismatches: int
    questions: dict[str, int] = field(default_factory=dict)
    repeats: int = 0
    answers: dict[str, int] = field(default_factory=dict)
    unanswered: int = 0
    idle_spells: int = 0
    breaks: int = 0
    stops: int = 0


class SimulatedPerson:
    """An older adult playing the 4x4 memory game with the robot.

    Drive it with world time: call :meth:`step` at (or after) :meth:`next_due` and whenever
    else is convenient, and :meth:`hear` whenever the robot does something. Behaviour does not
    depend on how often :meth:`step`, :meth:`heart_rate` or :meth:`true_state` are called:
    acts carry the time they were due, not the time they were collected, and heart-rate
    sampling uses its own random stream.

    Args:
        profile: Who the person is.
        board: The world's true board. The person changes it only through ``apply_move``.
        rng: Seeds the person's private random streams (behaviour and heart rate); two persons
            built from equally seeded generators behave identically.
        start_time: World time at which the person sits down (the drift origin).
        face_names: Names of the faces, by face id, used in what the person says.
    """

    def __init__(
        self,
        profile: PersonProfile,
        board: Board,
        rng: random.Random,
        *,
        start_time: float = 0.0,
        face_names: Sequence[str] = DEFAULT_FACE_NAMES,
    ) -> None:
        self._p = profile
        self._board = board
        self._faces = tuple(face_names)
        self._rng = random.Random(rng.getrandbits(64))
        hr_rng = random.Random(rng.getrandbits(64))
        self._clock = start_time
        self._affect = Affect(profile, start_time)
        self._hr = HeartRateModel(profile, self._affect, hr_rng, start_time)
        self._memory = CardMemory(
            profile.memory_capacity,
            profile.recall_prob,
            profile.forgetting_rate_per_s,
            profile.location_confusion_prob,
        )
        self._robot_busy_until = -math.inf
        self._line_start = self._line_end = -math.inf  # the robot's latest line
        self._replies: list[_Plan] = []
        self._outbox: list[PersonAct] = []
        self._plan: _Plan | None = None
        self._phase = _Phase.ROUND
        self._pause_kind = ""
        self._question: Utterance | None = None  # the question of the current round, if any
        self._last_said: Utterance | None = None  # what a "did you say ...?" or "say again" is about
        self._asked_this_round = False
        self._intended_second: int | None = None
        self._t_first = start_time
        self._last_round_matched: bool | None = None
        self._rounds: list[RoundRecord] = []
        self._moves = 0
        self._questions: Counter[str] = Counter()
        self._answers: Counter[str] = Counter()
        self._counts: Counter[str] = Counter()
        self._plan_from_board(start_time, fresh_round=True)

    # ------------------------------------------------------------------ public API

    @property
    def profile(self) -> PersonProfile:
        """The person's profile."""
        return self._p

    @property
    def stress(self) -> float:
        """Latent stress in [0, 1] at the person's clock (the latest time seen)."""
        return self._affect.at(self._clock)[0]

    @property
    def excitement(self) -> float:
        """Latent excitement in [0, 1] at the person's clock."""
        return self._affect.at(self._clock)[1]

    @property
    def last_round_matched(self) -> bool | None:
        """Whether the last two cards revealed matched; ``None`` before the first round."""
        return self._last_round_matched

    @property
    def clock(self) -> float:
        """The latest world time the person has been advanced to."""
        return self._clock

    @property
    def activity(self) -> Activity:
        """What the person is doing now, coarsely."""
        if self._phase is _Phase.OVER:
            return "finished"
        if self._phase is _Phase.IDLE:
            return "idle"
        if self._phase is _Phase.WAITING:
            return "waiting_answer"
        if self._phase is _Phase.PAUSED:
            return "on_break" if self._pause_kind == "break" else "stopped"
        return "playing"

    @property
    def waiting_for_robot(self) -> bool:
        """True while the person waits for an answer or for the robot to get them going again."""
        return self._phase is _Phase.WAITING or (
            self._phase is _Phase.PAUSED and self._pause_kind == "done"
        )

    @property
    def current_question(self) -> Utterance | None:
        """The help question the person asked in the current round, if any."""
        return self._question

    @property
    def rounds(self) -> tuple[RoundRecord, ...]:
        """Every reveal of two cards so far."""
        return tuple(self._rounds)

    @property
    def stats(self) -> PersonStats:
        """Counters over the game so far."""
        matches = sum(r.matched for r in self._rounds)
        return PersonStats(
            moves=self._moves,
            rounds=len(self._rounds),
            matches=matches,
            mismatches=len(self._rounds) - matches,
            questions=dict(self._questions),
            repeats=self._counts["repeats"],
            answers=dict(self._answers),
            unanswered=self._counts["unanswered"],
            idle_spells=self._counts["idle"],
            breaks=self._counts["break"],
            stops=self._counts["done"],
        )

    def next_due(self) -> float | None:
        """World time at which the person next needs stepping, or ``None`` if never again.

        Usually the time of the next act. It may also be a change of plan with no act (giving
        up waiting for an answer, the end of an idle spell), so :meth:`step` can return an
        empty list. Every wait has a timeout, so this is ``None`` only once the game is over
        and no reply is pending; use :attr:`waiting_for_robot` to know whether the person is
        waiting on the robot.
        """
        times = [r.t for r in self._replies]
        if self._plan is not None:
            times.append(self._plan.t)
        return min(times) if times else None

    def step(self, now: float) -> list[PersonAct]:
        """Carry out everything due by ``now`` and return the acts, in time order.

        Moves have already been applied to the board when this returns. Acts done while
        handling :meth:`hear` are returned by the next call.
        """
        self._advance(now)
        self._clock = max(self._clock, now)
        out, self._outbox = self._outbox, []
        return out

    def hear(self, act: RobotAct, now: float, duration: float) -> None:
        """The robot starts ``act`` at ``now``, lasting ``duration`` seconds; react to it.

        Anything the person had due before ``now`` is carried out first (and returned by the
        next :meth:`step`). The person stays silent while the robot talks. Reactions:

        * stress is relieved by ``profile.relief[family]`` for every act, known or not;
        * ``instruct.flip_back`` / ``instruct.remove_pair`` / ``instruct.flip_second`` /
          ``instruct.flip_cards`` hasten that move when it applies;
        * ``instruct.reengage`` (and ``instruct.flip_cards`` / ``instruct.flip_second``) end
          an idle spell, a break, a wait or a stop; ``encourage`` ends a stop;
        * ``help.*`` with ``cell`` and ``face`` is believed and remembered; with one card up,
          ``help.localise`` (or generic ``help``) with a face-down ``cell`` makes that the
          second card, and any answer ends a wait for one;
        * ``clarify.confirm`` is answered yes/no, truthfully with probability
          ``answer_accuracy``, judged against the current question;
        * ``clarify.repeat`` makes the person say the current question again;
        * ``greet`` before the first move delays the first move until after the greeting.
        """
        self._advance(now)
        now = max(now, self._clock)
        self._clock = now
        end = now + max(0.0, duration)
        self._robot_busy_until = max(self._robot_busy_until, end)
        self._line_start, self._line_end = now, end
        relief = self._p.relief.get(act.family, 0.0)
        if relief:
            self._affect.relieve(now, relief)
        before = {id(p): (p, p.t) for p in self._pending()}  # holding each keeps its id unique
        self._react(act, now, end)
        for p in self._pending():  # what the reaction timed from the line's end moves with it
            was = before[id(p)][1] if id(p) in before else None
            if was != p.t and p.t >= end:
                p.after_line, p.before_line = end, was if was is not None and was < p.t else None

    def robot_stopped(self, now: float) -> None:
        """The robot's latest line was cut short at ``now`` (actuation reported it ``interrupted``
        or ``failed``).

        The robot is silent from ``now``: whatever the person timed from the end of that line
        (an answer, a reaction to an instruction, a question held back while the robot talked)
        comes as much earlier as the line was cut, but never before the time it had before the
        line pushed it back. What they meant to do anyway is not moved. A stop from before the
        latest line began, or after it ended, changes nothing.
        """
        end = self._line_end
        if not self._line_start <= now < end:
            return
        self._advance(now)
        now = max(now, self._clock)
        if now >= end:
            return
        if self._robot_busy_until == end:  # else an earlier, longer line is still being said
            self._robot_busy_until = now
        for p in self._pending():
            if p.after_line == end:
                t = p.t - (end - now)
                p.t, p.after_line = t if p.before_line is None else max(t, p.before_line), now
        self._replies.sort(key=lambda r: r.t)

    def _pending(self) -> list[_Plan]:
        return [*self._replies, self._plan] if self._plan is not None else list(self._replies)

    def robot_speaking_until(self, t: float) -> None:
        """The robot is talking until world time ``t``: the person will not start talking before."""
        self._robot_busy_until = max(self._robot_busy_until, t)

    def heart_rate(self, now: float) -> float | None:
        """One heart-rate sensor reading at ``now`` in bpm, or ``None`` for a dropout.

        Includes noise, drift and artefacts. Meant to be sampled in time order (the physio
        sensor runs at 2 Hz); sampling does not change the person's behaviour.
        """
        return self._hr.sample(now)

    @property
    def true_heart_rate(self) -> float | None:
        """The noise- and artefact-free heart rate of the last :meth:`heart_rate` sample."""
        return self._hr.true_bpm

    @property
    def true_arousal_rise(self) -> float:
        """The heart-rate rise due to stress and excitement in the last :meth:`heart_rate`
        sample, as the heart follows it (lagged; no noise, drift, wander or arrhythmia)."""
        return self._hr.arousal_bpm

    def arousal_rise_at(self, now: float) -> float:
        """The heart-rate rise that stress and excitement at ``now`` drive, before the lag."""
        return self._hr.arousal_target_bpm(now)

    def true_state(self, now: float) -> UserState:
        """Ground-truth user state at ``now``.

        The person has one affective arousal (``paper/NOTES.md`` section 1: stressed is
        negative and excited positive *high arousal*) to which stress and excitement both
        contribute, just as both raise the heart rate. With ``k`` the profile's
        ``hr_arousal_exponent``, arousal is high when ``(stress / stress_threshold) ** k +
        (excitement / excitement_threshold) ** k > 1``: either one alone past its threshold, or
        both part of the way. Crossed with whether the last round matched (no round yet counts
        as not matched) it gives the paper's four states: excited, stressed (high) and pleased,
        neutral (low). The performance half is the person's latest round, whatever ``now`` is.
        """
        matched = self._last_round_matched is True
        if self.high_arousal_at(now):
            return "excited" if matched else "stressed"
        return "pleased" if matched else "neutral"

    def high_arousal_at(self, now: float) -> bool:
        """Whether the person's combined arousal is high at ``now`` (see :meth:`true_state`)."""
        stress, excitement = self._affect.at(now)
        p = self._p
        k = p.hr_arousal_exponent
        return (stress / p.stress_threshold) ** k + (excitement / p.excitement_threshold) ** k > 1.0

    def stress_at(self, now: float) -> float:
        """Latent stress at any world time ``now`` (not before the last event)."""
        return self._affect.at(now)[0]

    def excitement_at(self, now: float) -> float:
        """Latent excitement at any world time ``now`` (not before the last event)."""
        return self._affect.at(now)[1]

    # ------------------------------------------------------------------ event loop

    def _advance(self, now: float) -> None:
        while True:
            reply = self._replies[0] if self._replies else None
            plan = self._plan
            if reply is not None and (plan is None or reply.t <= plan.t):
                if reply.t > now:
                    return
                self._clock = max(self._clock, reply.t)
                self._fire_reply(reply)
            elif plan is not None:
                if plan.t > now:
                    return
                self._clock = max(self._clock, plan.t)
                self._fire_plan(plan)
            else:
                return

    def _robot_talking(self, t: float) -> bool:
        return t < self._robot_busy_until

    def _after_robot(self) -> float:
        return self._robot_busy_until + self._p.turn_gap_s

    def _fire_reply(self, reply: _Plan) -> None:
        if self._robot_talking(reply.t):
            reply.t, reply.after_line, reply.before_line = self._after_robot(), self._robot_busy_until, reply.t
            self._replies.sort(key=lambda r: r.t)
            return
        self._replies.pop(0)
        assert reply.utterance is not None
        self._say(reply.utterance, reply.t)
        if reply.action == "repeat":
            self._counts["repeats"] += 1
            self._extend_wait(reply.t)
        else:
            self._answers[reply.utterance.intent] += 1

    def _fire_plan(self, plan: _Plan) -> None:
        t = plan.t
        action = plan.action
        if action in {"ask", "say_pause"} and self._robot_talking(t):
            plan.t, plan.after_line, plan.before_line = self._after_robot(), self._robot_busy_until, plan.t
            return
        self._plan = None
        if action == "flip_first":
            self._do_flip_first(t)
        elif action == "flip_second":
            self._do_flip_second(t, plan)
        elif action == "flip_back":
            up = self._board.face_up
            if len(up) == 2 and not self._board.is_match(*up):
                self._move(FlipBack(tuple(up)), t)
            self._plan_from_board(t, fresh_round=True)
        elif action == "remove":
            up = self._board.face_up
            if len(up) == 2 and self._board.is_match(*up):
                self._move(RemovePair((up[0], up[1])), t)
                self._memory.forget(up[0])
                self._memory.forget(up[1])
            self._plan_from_board(t, fresh_round=True)
        elif action == "ask":
            assert plan.utterance is not None
            self._say(plan.utterance, t)
            self._question = self._last_said = plan.utterance
            self._questions[plan.utterance.intent] += 1
            self._phase = _Phase.WAITING
            self._plan = _Plan(t + self._p.help_answer_timeout_s, "give_up_waiting")
        elif action == "say_pause":
            assert plan.utterance is not None
            self._say(plan.utterance, t)
            self._last_said = plan.utterance  # "I'm done" can be confirmed or asked again too
            self._phase = _Phase.PAUSED
            self._pause_kind = plan.utterance.intent
            self._counts[self._pause_kind] += 1
            if self._pause_kind == "break":
                length = self._p.break_duration_s.sample(self._rng)
            else:
                length = self._p.done_resume_s
            self._plan = _Plan(t + length, "resume")
        elif action == "give_up_waiting":
            self._counts["unanswered"] += 1
            self._affect.add_stress(t, self._p.stress_gain_unanswered)
            self._resume(t)
        elif action == "resume":
            self._resume(t)
        else:  # pragma: no cover - plans are made only in this class
            raise AssertionError(f"unknown plan {action!r}")

    # ------------------------------------------------------------------ planning

    def _plan_from_board(self, t: float, *, fresh_round: bool, delay: float | None = None) -> None:
        if self._affect.idle:
            self._affect.set_idle(t, False)
        up = self._board.face_up
        if self._board.is_over:
            self._phase = _Phase.OVER
            self._plan = None
        elif not up:
            self._plan_round(t, fresh_round, delay)
        elif len(up) == 1:
            self._plan_second(t, delay)
        else:
            self._phase = _Phase.PAIR_UP
            matched = self._board.is_match(*up)
            wait = delay
            if wait is None:
                wait = (self._p.remove_delay_s if matched else self._p.look_time_s).sample(
                    self._rng
                )
            self._plan = _Plan(t + wait, "remove" if matched else "flip_back")

    def _resume(self, t: float, delay: float | None = None) -> None:
        self._pause_kind = ""
        self._plan_from_board(t, fresh_round=False, delay=delay)

    def _plan_round(self, t: float, fresh: bool, delay: float | None) -> None:
        p, rng = self._p, self._rng
        self._phase = _Phase.ROUND
        if fresh:
            self._asked_this_round = False
            self._question = self._last_said = None
            self._intended_second = None
            r = rng.random()
            if r < p.done_prob + p.break_prob:
                intent = "done" if r < p.done_prob else "break"
                utterance = make_utterance(intent, {}, rng, self._faces)
                self._plan = _Plan(
                    t + p.reply_delay_s.sample(rng), "say_pause", utterance=utterance
                )
                return
            if r < p.done_prob + p.break_prob + p.idle_prob:
                self._phase = _Phase.IDLE
                self._counts["idle"] += 1
                self._affect.set_idle(t, True)
                self._plan = _Plan(t + p.idle_duration_s.sample(rng), "resume")
                return
        wait = p.think_time_s.sample(rng) if delay is None else delay
        if not self._asked_this_round and len(self._board.face_down) > 2:
            question = self._maybe_question_at_round_start(t)
            if question is not None:
                self._asked_this_round = True
                self._plan = _Plan(t + wait, "ask", utterance=question)
                return
        self._plan = _Plan(t + wait, "flip_first")

    def _maybe_question_at_round_start(self, t: float) -> Utterance | None:
        p, rng = self._p, self._rng
        chance = p.help_question_prob + p.help_stress_gain * self._affect.at(t)[0]
        if rng.random() >= min(chance, 1.0):
            return None
        down = set(self._board.face_down)
        # "What was under B 2?" is asked about a card seen before whose face has faded.
        faded = sorted(
            c
            for c in self._memory.known_cells()
            if c in down and self._memory.strength(c, t) < p.faded_trace_strength
        )
        mix = dict(p.question_mix_round_start)
        if not faded:
            mix.pop("recall", None)
        return self._word_question(_pick(mix, rng), faded)

    def _plan_second(self, t: float, delay: float | None, forced: int | None = None) -> None:
        p, rng = self._p, self._rng
        self._phase = _Phase.FIRST_UP
        first = self._board.face_up[0]
        face = self._board.faces[first]
        gap = p.flip_gap_s.sample(rng) if delay is None else delay
        down = [c for c in self._board.face_down if c != first]
        if forced is not None:
            self._plan = _Plan(t + gap, "flip_second", cell=forced, source="robot")
            return
        if self._intended_second is not None and self._intended_second in down:
            self._plan = _Plan(t + gap, "flip_second", cell=self._intended_second, source="memory")
            return
        recalled = self._memory.retrieve(t, rng, down)
        partners = [c for c, f in sorted(recalled.items()) if f == face and c in down]
        if partners:
            self._plan = _Plan(t + gap, "flip_second", cell=partners[0], source="memory")
            return
        if not self._asked_this_round and len(down) > 1:
            question = self._maybe_question_with_one_up(t, first, face, down)
            if question is not None:
                self._asked_this_round = True
                self._plan = _Plan(t + gap, "ask", utterance=question)
                return
        unseen = [c for c in down if c not in recalled] or down
        self._plan = _Plan(t + gap, "flip_second", cell=rng.choice(unseen), source="explore")

    def _maybe_question_with_one_up(
        self, t: float, first: int, face: int, down: list[int]
    ) -> Utterance | None:
        p, rng = self._p, self._rng
        known = self._memory.known_cells()
        # Knowing one has seen the card but not where is what most prompts a question.
        stuck = any(f == face and c != first and c in down for c, f in known.items())
        chance = p.help_question_prob + p.help_stress_gain * self._affect.at(t)[0]
        if stuck:
            chance += p.help_stuck_prob
        if rng.random() >= min(chance, 1.0):
            return None
        mix = p.question_mix_stuck if stuck else p.question_mix_unsure
        seen = sorted(c for c in known if c in down)
        return self._word_question(_pick(mix, rng), seen)

    def _word_question(self, intent: str | None, recall_cells: list[int]) -> Utterance:
        """Word a question of ``intent``; a recall asks about one of ``recall_cells``."""
        rng = self._rng
        if intent is None or (intent == "recall" and not recall_cells):
            intent = "help"
        if intent == "recall":
            return make_utterance("recall", {"cell": rng.choice(recall_cells)}, rng, self._faces)
        up = self._board.face_up
        if not up and intent in {"localise", "identify"}:
            intent = "help"
        if intent == "localise":
            return make_utterance("localise", {"card": self._board.faces[up[0]]}, rng, self._faces)
        if intent == "identify":
            return make_utterance("identify", {"cell": up[0]}, rng, self._faces)
        return make_utterance("help", {}, rng, self._faces)

    # ------------------------------------------------------------------ doing

    def _move(self, move: Move, t: float) -> None:
        apply_move(self._board, move)
        self._moves += 1
        self._outbox.append(PersonAct("move", move, None, t))

    def _say(self, utterance: Utterance, t: float) -> None:
        self._outbox.append(PersonAct("say", None, utterance, t))

    def _do_flip_first(self, t: float) -> None:
        rng = self._rng
        if self._board.face_up:
            self._plan_from_board(t, fresh_round=False)
            return
        down = self._board.face_down
        recalled = self._memory.retrieve(t, rng, down)
        by_face: dict[int, list[int]] = {}
        for c, f in sorted(recalled.items()):
            by_face.setdefault(f, []).append(c)
        pairs = [cells[:2] for cells in by_face.values() if len(cells) >= 2]
        self._intended_second = None
        if pairs:
            cell, self._intended_second = rng.choice(pairs)
        else:
            unseen = [c for c in down if c not in recalled] or down
            cell = rng.choice(unseen)
        self._move(FlipUp(cell), t)
        self._memory.see(cell, self._board.faces[cell], t)
        self._t_first = t
        self._plan_second(t, None)

    def _do_flip_second(self, t: float, plan: _Plan) -> None:
        up = self._board.face_up
        cell = plan.cell
        if len(up) != 1 or cell is None or self._board.states[cell] is not CellState.FACE_DOWN:
            self._plan_from_board(t, fresh_round=False)
            return
        first = up[0]
        self._move(FlipUp(cell), t)
        self._memory.see(cell, self._board.faces[cell], t)
        self._intended_second = None
        matched = self._board.is_match(first, cell)
        self._last_round_matched = matched
        self._rounds.append(
            RoundRecord(len(self._rounds), (first, cell), self._t_first, t, matched, plan.source)
        )
        if matched:
            self._affect.match(t)
        else:
            self._affect.mismatch(t, confident=plan.source != "explore")
        self._plan_from_board(t, fresh_round=False)

    # ------------------------------------------------------------------ reacting

    def _react(self, act: RobotAct, now: float, end: float) -> None:
        b = act.behaviour
        phase = self._phase
        plan = self._plan
        if b == "greet":
            if self._moves == 0 and phase is _Phase.ROUND and plan is not None:
                plan.t = max(plan.t, end + self._p.think_time_s.sample(self._rng))
        elif b in {"instruct.flip_back", "instruct.remove_pair"}:
            wanted = "flip_back" if b == "instruct.flip_back" else "remove"
            if phase is _Phase.PAIR_UP and plan is not None and plan.action == wanted:
                plan.t = min(plan.t, self._reaction_end(end))
        elif b in {"instruct.flip_cards", "instruct.flip_second", "instruct.reengage"}:
            if phase in {_Phase.IDLE, _Phase.PAUSED, _Phase.WAITING}:
                self._resume(now, delay=self._reaction_end(end) - now)
            elif (
                b != "instruct.reengage"
                and plan is not None
                and plan.action in {"flip_first", "flip_second"}
            ):
                plan.t = min(plan.t, self._reaction_end(end))
        elif b == "encourage":
            if phase is _Phase.PAUSED and self._pause_kind == "done":
                self._resume(now, delay=self._reaction_end(end) - now)
        elif act.family == "help":
            self._use_help(act, now, end)
        elif b == "clarify.confirm":
            self._answer_confirmation(act, end)
        elif b == "clarify.repeat" and self._last_said is not None:
            q = self._last_said
            again = make_utterance(q.intent, q.slots, self._rng, self._faces)
            self._queue_reply(
                _Plan(end + self._p.reply_delay_s.sample(self._rng), "repeat", utterance=again)
            )

    def _reaction_end(self, end: float) -> float:
        return end + self._p.reaction_s.sample(self._rng)

    def _use_help(self, act: RobotAct, now: float, end: float) -> None:
        face = act.face
        cell = act.cell if act.cell is not None and 0 <= act.cell < N_CELLS else None
        if (cell is not None and face is not None and 0 <= face < len(self._faces)
                and self._board.states[cell] is not CellState.REMOVED):  # a taken pair is not remembered
            self._memory.see(cell, face, now)
        up = self._board.face_up
        forced = None
        if (
            len(up) == 1
            and cell is not None
            and cell != up[0]
            and self._board.states[cell] is CellState.FACE_DOWN
        ):
            pointed = act.behaviour in {"help", "help.localise"}
            names_partner = face is not None and face == self._board.faces[up[0]]
            if pointed or names_partner:
                forced = cell
        if forced is not None and self._phase in {_Phase.WAITING, _Phase.FIRST_UP}:
            self._plan_second(now, self._reaction_end(end) - now, forced=forced)
        elif self._phase is _Phase.WAITING:
            self._resume(now, delay=self._reaction_end(end) - now)

    def _answer_confirmation(self, act: RobotAct, end: float) -> None:
        truth = self._last_said is not None and _confirms(act, self._last_said)
        if self._rng.random() >= self._p.answer_accuracy:
            truth = not truth
        reply = make_utterance("yes" if truth else "no", {}, self._rng, self._faces)
        self._queue_reply(
            _Plan(end + self._p.reply_delay_s.sample(self._rng), "answer", utterance=reply)
        )

    def _queue_reply(self, reply: _Plan) -> None:
        self._replies.append(reply)
        self._replies.sort(key=lambda r: r.t)
        self._extend_wait(reply.t)

    def _extend_wait(self, t: float) -> None:
        # A clarification dialogue is progress: the person keeps waiting for the answer.
        if self._phase is _Phase.WAITING and self._plan is not None:
            self._plan.t = max(self._plan.t, t + self._p.help_answer_timeout_s)


def _pick(weights: dict[str, float], rng: random.Random) -> str | None:
    """One key drawn with probability proportional to its weight (``None`` if all are 0)."""
    names = sorted(k for k, w in weights.items() if w > 0)
    if not names:
        return None
    return rng.choices(names, weights=[weights[n] for n in names])[0]


def _confirms(act: RobotAct, question: Utterance) -> bool:
    """Whether the robot's confirmation ``act`` describes ``question`` correctly."""
    if act.intent is not None and act.intent != question.intent:
        return False
    if (
        question.intent == "localise"
        and act.face is not None
        and act.face != question.slots.get("card")
    ):
        return False
    return not (
        question.intent in {"recall", "identify"}
        and act.cell is not None
        and act.cell != question.slots.get("cell")
    )
