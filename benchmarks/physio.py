"""Physio benchmark: arousal and user state read from heart rate, against the simulated person.

Run ``python -m benchmarks.physio`` (``--quick`` for a smoke run, ``--games N`` per profile).
Everything runs offline in one process, no bus: for each bundled person profile and seed, a
:class:`common.sim.SimulatedPerson` plays a whole game while

- its ear-clip sensor (:meth:`SimulatedPerson.heart_rate`, with noise, drift, wander,
  respiratory arrhythmia, dropouts and spikes) is sampled at 2 Hz into the physio service's
  own :class:`~services.physio.timeline.PhysioCore` (baseline taken when the game starts);
- a stand-in robot reacts as deliberation's rule policy does: it greets, celebrates a match,
  encourages after a mismatch when it reads the person as stressed (else tells them to flip
  the cards back), answers help questions and re-engages an idle person, each act taking
  3 s; what it does eases the person's stress by their hidden preferences, so the loop is
  closed through the robot's reading of the person. It judges the state for a round's
  reaction when deliberation does, by deliberation's own rule
  (:func:`~services.deliberation.user_state.reaction_delay_s`,
  :class:`~services.deliberation.user_state.HeldReaction`, the defaults of
  ``outcome_settle_s`` / ``outcome_settle_on_high``): held until a sample after the outcome
  reads high or the settle time has passed, at once if the person acts first or the sensor is
  lost, dropped if the person's act ends the game;
- every 2 Hz grid point is scored against the hidden truth (:meth:`SimulatedPerson.true_state`).

Figures (all from the moment the baseline is ready until the last pair is removed):

- ``arousal_accuracy``: share of grid points where physio's arousal (unknown counts as low,
  as deliberation reads it) agrees with the truth's (high = stressed or excited);
- ``detection_delay_s_p50`` / ``_p90`` and ``hit_rate``: for every spell of true high
  arousal (a run of stressed or excited grid points, named by its first state), the time from
  its onset to the first high-arousal sample within it, over the spells where physio still
  reads low at the onset (``spells_already_high_at_onset`` counts the others, mostly the
  lagging tail of an earlier spell: hits, with no delay to speak of); a spell with no high
  sample is a miss;
- ``false_high_per_min``: low-to-high switches of physio's arousal while the truth is calm,
  per minute of calm;
- user-state accuracy per state: for each true state, the share of grid points where
  ``services.deliberation.user_state.fuse(arousal, last round matched)`` names it (recall),
  against the paper's 82.8 / 81.2 / 76.7 / 80.3 % (excited / pleased / neutral / stressed).
  This is the state deliberation holds: it re-fuses on every heart-rate sample and at every
  round outcome. ``confusion`` counts grid points by (true, fused) state; ``error_causes``
  splits the wrong ones by :data:`CAUSES`. ``at_decision_accuracy`` scores only the moments
  the stand-in robot decides (its reactions to rounds, requests, idle time-outs), on the state
  it decided on; ``at_reaction_accuracy`` only its reactions to rounds (when it chose them),
  with ``reaction_latency_s_*`` from the outcome to that choice and ``reaction_how`` what
  ended the wait; ``at_outcome_accuracy`` is the state fused at the outcome instant (what the
  robot reacting at once decides on) and ``after_outcome_accuracy`` 2 s after it.

Pipeline variants compared: the paper's literal rule, the project default (the paper plus the
artefact filter), the default with a robot reacting at the outcome instant
(``default_react_at_once``, deliberation before the settle), smoothing, debounce and lag
compensation options, and two ceilings that no sensor can reach:
a perfect sensor (the noise-free heart rate, still with drift, wander and respiratory
arrhythmia) and an instant, noise-free sensor (only the rise that stress and excitement
cause, with no lag). Two more rows run the default pipeline on other simulated people (a
sensitivity of the person model, not a setting): people who feel aroused from the paper's
5 bpm rise, and people whose heart follows arousal three times more slowly. The rows
``settle_<s>`` (and ``settle_<s>_wait``, without ending the wait on a high sample) sweep the
settle time on the default pipeline; they appear in the decisions table only. Every row reads
arousal by physio's rule (its pipeline's reading, passed on) except ``fitted``: the default
pipeline read by deliberation's fitted arousal model (:mod:`services.deliberation.arousal_model`,
bundled parameters), which is deliberation's default (``deliberation.arousal.model``); the
summary's ``deliberation_default`` names the row that is. These rows keep the paper's fixed
baseline (:func:`_fixed`); ``default_tracking`` and ``fitted_tracking`` are the same two with the
tracking baseline, the pipeline's default (the same figures in games under five minutes).

The baseline over long games (``docs/physio.md``, "The baseline over a long game"):

- long games (rows ``long_<scenario>_<fixed|tracking>[_fitted]``, ``--long-games`` per profile):
  the same closed loop with every person playing :data:`LONG_SLOW_PLAY` times more slowly
  (about 20-minute games), their resting rate drifting as profiled, rising or falling 0.3 bpm/min,
  or settling 12 bpm after sitting down (:data:`LONG_SCENARIOS`);
- scripted sessions (``--sessions`` per profile): 26 minutes of the profiles' heart model with
  four sustained responses (+8 to +15 bpm, 1 to 5 minutes, :data:`EPISODES_MIN`) on a flat,
  drifting or settling resting rate, scored per response (share read high, how far the
  baseline moved during it) and in calm;
- ``--tracking-eval``: tracking against fixed, paired on the same seeds, on the three blocks of
  standard games and on the long games, and the requirement for tracking to be the default
  (:func:`_adopt_tracking`); ``--baseline-sweep``: its parameters one at a time.

The last line printed is one JSON object with every figure.

The fitted arousal model (``docs/physio.md``, "A fitted estimator"):

- ``--arousal-log OUT [--games N --seed-offset K] [--arousal-params FILE]`` writes a labelled
  log (JSON lines: one row per valid grid point and per robot decision, the estimator's
  features and the truth's arousal) for ``brian physio fit-arousal``;
- ``--fit-arousal OUT`` fits it by the documented procedure (:func:`fit_in_two_rounds`, on
  ``--train-games`` games per profile at seed offset 600) and writes the parameters; this is
  how ``services/deliberation/arousal_fitted.json`` is made;
- ``--fitted-eval`` fits it the same way and compares it with the rule on the held-out blocks
  at offsets 0, 200 and 400, on the two person sensitivities, with other threshold choices and
  feature ablations, and leaving each profile out of the fit in turn
  (:func:`fitted_evaluation`); the paired intervals resample seeds.
"""

from __future__ import annotations

import argparse
import dataclasses
import json
import math
import random
import statistics
import sys
import time
from collections import Counter
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from typing import Any

from benchmarks._util import machine_info, percentile
from common.game import Board
from common.game.moves import FlipBack, RemovePair
from common.sim import QUESTION_INTENTS, PersonProfile, RobotAct, SimulatedPerson, available_profiles, load_profile
from common.sim.affect import HeartRateModel
from services.deliberation.clarification import Request
from services.deliberation.policy import RulePolicy, Situation
from services.deliberation.config import DeliberationSettings
from services.deliberation.arousal_fit import fit_arousal
from services.deliberation.arousal_model import (COMPACT, FEATURES, ArousalEstimator, ArousalParams, ArousalSettings,
                                                 FittedArousal, load_params, make_estimator, save_params)
from services.deliberation.user_state import FOLLOW_UP, HeldReaction, UserStateRule, fuse, reaction_delay_s
from services.physio.pipeline_config import PipelineConfig
from services.physio.timeline import PhysioCore, SampleEntry

STATES = ("excited", "pleased", "neutral", "stressed")
PAPER = {"excited": 0.828, "pleased": 0.812, "neutral": 0.767, "stressed": 0.803}
"""Chan & Nejat 2012, average user-state prediction accuracy per state (paper/NOTES.md s1)."""

HIGH = frozenset({"excited", "stressed"})
_S = 1_000_000_000
_PERIOD_S = 0.5
ACT_DURATION_S = 3.0
GREET_DURATION_S = 6.0
IDLE_TIMEOUT_S = 25.0
ANSWER_DELAY_S = 1.0
MAX_GAME_S = 3600.0

Sensor = str  # "clip" | "perfect" | "instant"

SLOW_PLAY_FIELDS = ("think_time_s", "flip_gap_s", "look_time_s", "remove_delay_s")
"""The person's timings that :attr:`Variant.slow_play` stretches."""


@dataclass(frozen=True)
class Variant:
    """One pipeline set-up to measure.

    Attributes:
        name: Row label.
        pipeline: Pipeline settings.
        sensor: ``clip`` (the simulated ear clip), ``perfect`` (noise- and artefact-free heart
            rate) or ``instant`` (resting rate plus the arousal rise, no lag, no noise).
        note: What the row is.
        person: Changes to every person profile (a sensitivity of the person model, not a
            pipeline setting), as ``PersonProfile.with_changes`` takes them.
        slow_play: Every person takes this many times longer to think, flip, look and take a
            pair (the medians of ``think_time_s``, ``flip_gap_s``, ``look_time_s``,
            ``remove_delay_s``): the long games of slow players.
        hr_settle: ``(bpm, tau_s)``: the person's heart starts ``bpm`` above its resting rate and
            settles to it with time constant ``tau_s`` (sitting down after walking in); added to
            every reading.
    """

    name: str
    pipeline: PipelineConfig
    sensor: Sensor = "clip"
    note: str = ""
    person: tuple[tuple[str, float], ...] = ()
    slow_play: float = 1.0
    hr_settle: tuple[float, float] | None = None
    settle_s: float | None = None
    settle_on_high: bool | None = None
    arousal_model: str = "rule"
    arousal_params: ArousalParams | None = None

    def estimator(self) -> ArousalEstimator:
        """Deliberation's arousal estimator for this row (by name, as its config selects it; or
        the fitted model with in-memory parameters, for the held-out evaluation)."""
        if self.arousal_params is not None:
            return FittedArousal(self.arousal_params)
        return make_estimator(ArousalSettings(model=self.arousal_model))


def _fixed(**changes: Any) -> PipelineConfig:
    """The pipeline with the paper's fixed baseline. Every row but the ``*_tracking`` and long-game
    ones uses it, so that their figures mean what they meant before the tracking baseline became
    the default, and the fitted model's training games (:data:`DEFAULT_VARIANT`) stay the games
    its bundled parameters were fitted on. In the standard games (2-6 minutes) the default
    tracking baseline reads the same: it starts to move after five minutes."""
    return PipelineConfig(baseline="fixed", **changes)


BASELINE_MODES = {"fixed": _fixed(), "tracking": PipelineConfig(baseline="tracking")}
"""The two baselines, as the long-game rows, the scripted sessions and the comparisons read them."""


SETTLE_S = DeliberationSettings().outcome_settle_s
"""Deliberation's default ``outcome_settle_s``: the stand-in robot holds a round's reaction this
long, by deliberation's own rule (:func:`reaction_delay_s`, :class:`HeldReaction`)."""
SETTLE_ON_HIGH = DeliberationSettings().outcome_settle_on_high
"""Deliberation's default ``outcome_settle_on_high``."""

SETTLE_SWEEP = (0.0, 0.5, 1.0, 1.5, 2.0, 2.5, 3.0)
"""Settle times tried on the default pipeline (rows ``settle_<s>``)."""


VARIANTS = (
    Variant("paper", _fixed(max_jump_bpm_per_s=None), note="literal: 10-reading baseline, > +5 bpm, no filter"),
    Variant("default", _fixed(), note="paper + artefact filter, fixed baseline (the project default before the "
                                      "tracking baseline, which reads these games the same: default_tracking)"),
    Variant("default_react_at_once", _fixed(), settle_s=0.0,
            note="default, the robot choosing its reaction to a round at the outcome instant (before)"),
    Variant("smooth4", _fixed(smoothing_samples=4), note="default + 2 s moving mean"),
    Variant("debounce2", _fixed(arousal_on_samples=2), note="default + high after 2 samples in a row"),
    Variant("debounce3", _fixed(arousal_on_samples=3), note="default + high after 3 samples in a row"),
    Variant("lagcomp_2s_w4", _fixed(lag_compensation_s=2.0, lag_slope_samples=4),
            note="default + lag compensation: delta + 2 s x slope over 4 samples (2 s)"),
    Variant("lagcomp_2s_w8", _fixed(lag_compensation_s=2.0, lag_slope_samples=8),
            note="default + lag compensation: delta + 2 s x slope over 8 samples (4 s, one breath)"),
    Variant("lagcomp_1s_w8", _fixed(lag_compensation_s=1.0, lag_slope_samples=8),
            note="default + half lag compensation: delta + 1 s x slope over 8 samples"),
    Variant("fitted", _fixed(), arousal_model="fitted",
            note="default pipeline, deliberation's fitted arousal model (bundled parameters, fitted on seeds 600-699)"),
    Variant("default_tracking", PipelineConfig(baseline="tracking"),
            note="default with the tracking baseline (the pipeline's default, read by the rule)"),
    Variant("fitted_tracking", PipelineConfig(baseline="tracking"), arousal_model="fitted",
            note="the pipeline's default (tracking baseline) read by deliberation's fitted model: both defaults"),
    Variant("lagcomp_2s_w8_perfect", _fixed(lag_compensation_s=2.0, lag_slope_samples=8), "perfect",
            note="lag compensation on the noise-free heart rate (what it could give without sensor noise)"),
    Variant("ceiling_perfect", _fixed(), "perfect", note="default on the noise-free heart rate (a ceiling)"),
    Variant("ceiling_instant", _fixed(), "instant", note="default on lag- and noise-free arousal rise (a ceiling)"),
    Variant("ceiling_instant_6bpm", _fixed(arousal_threshold_bpm=6.0), "instant",
            note="diagnostic only: the instant ceiling with the simulator's hidden 6 bpm threshold"),
    # Sensitivities of the person model (the default pipeline on other simulated people).
    Variant("person_feels_5bpm", _fixed(),
            person=(("stress_threshold", math.sqrt(5.0 / 45.0)), ("excitement_threshold", math.sqrt(5.0 / 25.0))),
            note="people who feel aroused from a 5 bpm rise (the paper's threshold) instead of 6"),
    Variant("person_slow_heart", _fixed(), person=(("hr_response_tau_s", 6.0),),
            note="people whose heart follows arousal with tau 6 s (vision_physio.md s6) instead of 2 s"),
)

SWEEP_VARIANTS = tuple(Variant(f"settle_{x:g}{'' if on_high else '_wait'}", _fixed(), settle_s=x,
                              settle_on_high=on_high,
                              note=f"default pipeline, round reactions held {x:g} s"
                                   + (" or until a sample reads high" if on_high else ""))
                       for on_high in (True, False) for x in SETTLE_SWEEP if x > 0 or on_high)
"""The settle sweep: reported in the decisions table only."""

LONG_SLOW_PLAY = 6.0
"""Long games: the bundled people playing six times more slowly (a median 18 s to choose a card),
which makes a game last about 20 minutes (medians 17-23 by scenario), as a slow player's can."""

LONG_SCENARIOS: tuple[tuple[str, str, dict[str, Any]], ...] = (
    ("own", "the profiles' own drift (-0.1 bpm/min)", {}),
    ("drift_up", "resting rate rising 0.3 bpm/min", {"person": (("hr_drift_bpm_per_min", 0.3),)}),
    ("drift_down", "resting rate falling 0.3 bpm/min", {"person": (("hr_drift_bpm_per_min", -0.3),)}),
    ("settle", "heart 12 bpm above rest at the start, settling with tau 2 min (82 to 70 for a resting 70)",
     {"hr_settle": (12.0, 120.0)}),
)
"""The long-game scenarios: (name, what, :class:`Variant` fields)."""


def long_variants(tracking: PipelineConfig | None = None) -> tuple[Variant, ...]:
    """Every long-game row: each scenario read with the fixed and the tracking baseline, by the
    rule and by the fitted model (``long_<scenario>_<fixed|tracking>[_fitted]``)."""
    modes = {"fixed": BASELINE_MODES["fixed"], "tracking": tracking or BASELINE_MODES["tracking"]}
    return tuple(Variant(f"long_{name}_{mode}{'_fitted' if model == 'fitted' else ''}", cfg,
                         slow_play=LONG_SLOW_PLAY, arousal_model=model, note=f"long games, {what}; {mode} baseline",
                         **fields)
                 for model in ("rule", "fitted") for name, what, fields in LONG_SCENARIOS
                 for mode, cfg in modes.items())


CAUSES = ("threshold", "lag", "physiology", "sensor")
"""Why a grid point's arousal was judged wrongly, checked in this order (:func:`_cause`):
``threshold``: even the rise that stress and excitement drive, read at once and without noise,
is on the other side of the pipeline's threshold from the person's felt arousal;
``lag``: the heart has not yet followed that rise (or has not come down yet);
``physiology``: the noise-free heart rate against the baseline (drift, wander, respiratory
arrhythmia, a baseline taken on a high or low moment) is on the wrong side;
``sensor``: what is left: sensor noise, spikes and dropouts, and the pipeline's own filtering."""


@dataclass
class Point:
    """One 2 Hz grid point of a game."""

    t: float
    truth: str
    arousal: str
    lost: bool
    matched: bool | None
    held: str
    cause: str = ""


@dataclass
class Game:
    """What one game gave: its grid points and the round outcomes."""

    profile: str
    seed: int
    points: list[Point] = field(default_factory=list)
    outcomes: list[tuple[str, str]] = field(default_factory=list)
    decisions: list[tuple[str, str]] = field(default_factory=list)
    reactions: list[tuple[str, str]] = field(default_factory=list)
    reaction_latency_s: list[float] = field(default_factory=list)
    reaction_how: Counter[str] = field(default_factory=Counter)
    outcome_times: list[float] = field(default_factory=list)
    duration_s: float = 0.0
    rounds: int = 0


def _settle_bpm(settle: tuple[float, float] | None, t: float) -> float:
    """How far above its resting rate a settling heart still is at ``t`` (0 without settling)."""
    if settle is None:
        return 0.0
    bpm, tau_s = settle
    return bpm * math.exp(-t / tau_s)


def _instant_hr(p: PersonProfile, person: SimulatedPerson, t: float) -> float:
    return p.resting_hr_bpm + person.arousal_rise_at(t)


def _cause(truth_high: bool, threshold: float, rise: float, lagged: float, true_delta: float | None) -> str:
    """The first of :data:`CAUSES` that explains a wrong arousal reading."""
    if (rise > threshold) != truth_high:
        return "threshold"
    if (lagged > threshold) != truth_high:
        return "lag"
    if true_delta is not None and (true_delta > threshold) != truth_high:
        return "physiology"
    return "sensor"


def play_game(profile: PersonProfile, seed: int, variant: Variant, rule: UserStateRule | None = None,
              log: list[dict[str, Any]] | None = None) -> Game:
    """One closed-loop game of ``profile`` (seeded), read through ``variant``.

    Args:
        profile: The simulated person (with ``variant.person`` applied to it).
        seed: Seeds the deal, the person and its sensor.
        variant: Pipeline settings, sensor, person changes, the robot's settle time and its
            arousal estimator.
        rule: The user-state fusion table (default: deliberation's).
        log: If given, one labelled row per valid grid point after the baseline is appended
            (the estimator's features, the truth's arousal as ``label``): the fitted arousal
            model's training data (:func:`write_arousal_log`).
    """
    rule = rule or UserStateRule()
    settle_s = SETTLE_S if variant.settle_s is None else variant.settle_s
    held = HeldReaction(SETTLE_ON_HIGH if variant.settle_on_high is None else variant.settle_on_high)
    held_matched = False
    if variant.person:
        profile = profile.with_changes(**dict(variant.person))
    if variant.slow_play != 1.0:
        profile = profile.with_changes(**{f: {"median_s": getattr(profile, f).median_s * variant.slow_play,
                                              "sigma": getattr(profile, f).sigma} for f in SLOW_PLAY_FIELDS})
    rng = random.Random(seed)
    board = Board.deal(rng)
    person = SimulatedPerson(profile, board, rng)
    core = PhysioCore(variant.pipeline)
    estimator = variant.estimator()
    policy = RulePolicy()
    game = Game(profile.name, seed)
    threshold = variant.pipeline.arousal_threshold_bpm

    arousal = "unknown"
    lost = False
    robot: list[tuple[float, RobotAct, float]] = []  # acts due, kept sorted
    last_person_act = 0.0
    idle_repeats = 0
    n_rounds = 0
    next_grid = 0.0

    def robot_do(t: float, behaviour: str, duration: float = ACT_DURATION_S) -> None:
        robot.append((t, RobotAct(behaviour), duration))
        robot.sort(key=lambda a: a[0])

    def fused_now() -> str:
        # Deliberation re-fuses on every heart-rate sample and at every round outcome
        # (brain.heart_rate / card_event), so the state it decides on is the latest fusion.
        return fuse("unknown" if lost else arousal, person.last_round_matched, rule)

    def decide(t: float, situation: Situation) -> None:
        truth = person.true_state(t)
        game.decisions.append((truth, situation.user_state))
        if log is not None and not lost and estimator.features.last is not None:
            log.append({"at": "decision", "features": estimator.features.last, "label": int(truth in HIGH),
                        "state": truth, "trigger": situation.trigger, "profile": profile.name, "seed": seed, "t": t})
        choice = policy.choose(situation)
        if choice is not None:
            robot_do(t + (ANSWER_DELAY_S if situation.trigger == "request" else 0.0), choice.behaviour)

    def react(t: float, how: str, follow_up: str | None = None) -> None:
        # Deliberation's held round reaction, judged now (brain._take_held / _settled). When the
        # person's act does what the round asks (``follow_up``), the brain answers both with the
        # act's situation, knowing the round (``Situation.after_round``).
        trigger = held.take()
        if trigger is None:
            return
        state = fuse("unknown" if lost else arousal, held_matched, rule)
        game.reactions.append((person.true_state(t), state))
        game.reaction_latency_s.append(t - held.since_s)
        game.reaction_how[how] += 1
        if follow_up is not None:
            decide(t, Situation(follow_up, 0, False, state, pairs_found=board.pairs_removed, after_round=trigger))
        else:
            decide(t, Situation(trigger, 2, held_matched, state, pairs_found=board.pairs_removed))

    def person_acts(t: float) -> None:
        nonlocal last_person_act, idle_repeats, n_rounds, held_matched
        for act in person.step(t):
            if held.held:  # the person acted first: react to the round before handling the act
                if board.is_over:  # ... unless that ended the game: the closing line answers it
                    held.drop()
                    game.reaction_how["dropped_game_over"] += 1
                else:
                    react(act.t, "person_acted", _follow_up(held.trigger, act))
            last_person_act, idle_repeats = act.t, 0
            if act.kind == "say" and act.utterance is not None:
                intent = act.utterance.intent
                if intent in QUESTION_INTENTS or intent in ("break", "done"):
                    decide(act.t, Situation("request", 0, False, fused_now(), request=Request(intent, (), 1.0)))
        if len(person.rounds) > n_rounds:
            n_rounds = len(person.rounds)
            matched = bool(person.last_round_matched)
            estimator.outcome(t, matched)
            state = fused_now()
            game.outcomes.append((person.true_state(t), state))
            game.outcome_times.append(t)
            trigger = "round_matched" if matched else "round_mismatched"
            if held.hold(trigger, t, reaction_delay_s(settle_s, have_heart_rate=not lost)):
                held_matched = matched
            else:
                game.reactions.append((person.true_state(t), state))
                game.reaction_latency_s.append(0.0)
                game.reaction_how["at_once"] += 1
                decide(t, Situation(trigger, 2, matched, state, pairs_found=board.pairs_removed))

    core.start_game(0)
    estimator.start_game(0.0)
    robot_do(0.0, "greet", GREET_DURATION_S)
    baseline: float | None = None
    while not board.is_over and next_grid <= MAX_GAME_S:
        due = person.next_due()
        t_robot = robot[0][0] if robot else math.inf
        t_person = due if due is not None else math.inf
        t_idle = last_person_act + IDLE_TIMEOUT_S * (idle_repeats + 1)
        t_held = held.due_s if held.held else math.inf
        t = min(next_grid, t_robot, t_person, t_idle, t_held)
        if t == t_robot:
            _, act, duration = robot.pop(0)
            estimator.robot_act(t, act.behaviour)
            person.hear(act, t, duration)
        elif t == t_person:
            person_acts(t)
        elif t == t_idle:
            decide(t, Situation("idle", 0, False, fused_now(), idle_repeats=idle_repeats))
            idle_repeats += 1
        elif t == t_held and t < next_grid:
            react(t, "settled")
        else:
            # A grid point: the sensor is read and physio publishes one sample.
            g = next_grid
            next_grid = round(next_grid + _PERIOD_S, 6)
            reading = person.heart_rate(g)
            if variant.sensor == "perfect":
                reading = person.true_heart_rate
            elif variant.sensor == "instant":
                reading = _instant_hr(profile, person, g)
            settling = _settle_bpm(variant.hr_settle, g)
            if reading is not None:
                reading += settling
            for e in core.feed(round(g * _S), reading, reading is not None):
                if isinstance(e, SampleEntry):
                    arousal = estimator.sample(g, e.valid, e.delta_bpm, e.arousal)
                    if baseline is not None and e.baseline_bpm is not None:
                        baseline = e.baseline_bpm  # a tracking baseline moves
                elif e.state in ("lost", "recovered"):
                    lost = e.state == "lost"
                    if lost:
                        react(g, "sensor_lost")
                else:
                    baseline = e.baseline_bpm
            if g > held.since_s and held.responded("unknown" if lost else arousal):
                react(g, "heart_responded")
            if baseline is not None:
                truth = person.true_state(g)
                level = "unknown" if lost else arousal
                cause = ""
                if (level == "high") != (truth in HIGH):
                    true_hr = person.true_heart_rate
                    cause = _cause(truth in HIGH, threshold, person.arousal_rise_at(g), person.true_arousal_rise,
                                   None if true_hr is None else true_hr + settling - baseline)
                game.points.append(Point(g, truth, arousal, lost, person.last_round_matched, fused_now(), cause))
                if log is not None and not lost and estimator.features.last is not None:
                    log.append({"at": "grid", "features": estimator.features.last, "label": int(truth in HIGH),
                                "state": truth, "profile": profile.name, "seed": seed, "t": g})
    game.duration_s = next_grid
    game.rounds = n_rounds
    return game


# -- long sessions with sustained responses (scripted) ------------------------------------------

SESSION_MIN = 26.0
"""Length of a scripted session, minutes."""
EPISODES_MIN: tuple[tuple[float, float, float], ...] = ((4.0, 1.0, 8.0), (9.0, 3.0, 10.0), (15.0, 5.0, 15.0),
                                                         (22.0, 2.0, 8.0))
"""The sustained responses of a scripted session: (start, length in minutes, rise in bpm)."""
SESSION_SCENARIOS: tuple[tuple[str, float, tuple[float, float] | None], ...] = (
    ("flat", 0.0, None), ("drift_up", 0.3, None), ("drift_down", -0.3, None), ("settle", 0.0, (12.0, 120.0)))
"""(name, resting drift in bpm/min, settle as in :attr:`Variant.hr_settle`)."""
CALM_AFTER_S = 15.0
"""After a response ends the heart takes a few of its 2 s time constants to come down: the
first this many seconds are scored neither as response nor as calm."""


class _ScriptedAffect:
    """Stress that drives the heart ``rise`` bpm above rest during each episode and not at all
    elsewhere (``HeartRateModel`` wants stress and excitement at a time)."""

    def __init__(self, profile: PersonProfile, episodes: tuple[tuple[float, float, float], ...]) -> None:
        k, gain = profile.hr_arousal_exponent, profile.stress_hr_gain_bpm
        self._spans = [(60.0 * a, 60.0 * (a + d), (rise / gain) ** (1.0 / k)) for a, d, rise in episodes]

    def at(self, t: float) -> tuple[float, float]:
        return next((s for a, b, s in self._spans if a <= t < b), 0.0), 0.0


def session_readings(profile: PersonProfile, seed: int, drift: float,
                     settle: tuple[float, float] | None) -> list[tuple[float, float | None, str, float]]:
    """One scripted session of ``profile``'s heart (its noise, wander, breathing, dropouts and
    spikes; ``drift`` bpm/min; settling), 2 Hz: (time, reading, ``episode`` | ``calm`` |
    ``after``, the resting rate without wander)."""
    p = profile.with_changes(hr_drift_bpm_per_min=drift)
    heart = HeartRateModel(p, _ScriptedAffect(p, EPISODES_MIN), random.Random(seed), 0.0)  # type: ignore[arg-type]
    spans = [(60.0 * a, 60.0 * (a + d)) for a, d, _ in EPISODES_MIN]
    out = []
    for i in range(int(SESSION_MIN * 120)):
        t = 0.5 * (i + 1)
        reading = heart.sample(t)
        offset = _settle_bpm(settle, t)
        if reading is not None:
            reading += offset
        kind = ("episode" if any(a <= t < b for a, b in spans)
                else "after" if any(b <= t < b + CALM_AFTER_S for _, b in spans) else "calm")
        out.append((t, reading, kind, p.resting_hr_bpm + drift * t / 60.0 + offset))
    return out


def score_session(cfg: PipelineConfig, readings: list[tuple[float, float | None, str, float]]) -> dict[str, Any]:
    """One session read by ``cfg`` from a game start at 0: high points by kind and per episode,
    the baseline's movement over each episode and its distance from the resting rate at the end."""
    core = PhysioCore(cfg)
    core.start_game(0)
    high: Counter[str] = Counter()
    n: Counter[str] = Counter()
    at: dict[float, float | None] = {}
    last: tuple[float, float] = (0.0, 0.0)
    for t, bpm, kind, rest in readings:
        for e in core.feed(round(t * _S), bpm, bpm is not None):
            if isinstance(e, SampleEntry) and e.baseline_bpm is not None:
                ep = next((a for a, d, _ in EPISODES_MIN if 60 * a <= t < 60 * (a + d)), None)
                key = kind if ep is None else f"episode_{ep:g}"
                n[key] += 1
                high[key] += e.arousal == "high"
                at[t] = e.baseline_bpm
                last = (e.baseline_bpm, rest)
    moved = [at.get(60.0 * (a + d) - 0.5, math.nan) - at.get(60.0 * a, math.nan) for a, d, _ in EPISODES_MIN]
    return {"n": dict(n), "high": dict(high), "absorbed_bpm": moved, "end_error_bpm": last[0] - last[1]}


def run_sessions(profiles: list[str], sessions: int, modes: dict[str, PipelineConfig],
                 seed_offset: int = 0) -> dict[str, dict[str, Any]]:
    """Every scripted scenario read by every mode, on the same sessions (profile ``k``, session
    ``i``: seed ``1000 k + seed_offset + i``)."""
    loaded = [load_profile(p) for p in profiles]
    out: dict[str, dict[str, Any]] = {}
    for name, drift, settle in SESSION_SCENARIOS:
        data = [session_readings(p, 1000 * k + seed_offset + i, drift, settle)
                for k, p in enumerate(loaded) for i in range(sessions)]
        for mode, cfg in modes.items():
            runs = [score_session(cfg, d) for d in data]
            n = sum((Counter(r["n"]) for r in runs), Counter())
            high = sum((Counter(r["high"]) for r in runs), Counter())
            episodes = [k for k in n if k.startswith("episode_")]
            out[f"{name}_{mode}"] = {
                "scenario": name, "mode": mode, "sessions": len(runs),
                "calm_high": high["calm"] / n["calm"],
                "episode_high": sum(high[k] for k in episodes) / sum(n[k] for k in episodes),
                "episode_high_each": {f"{a:g}min_{d:g}min_+{r:g}": high[f"episode_{a:g}"] / n[f"episode_{a:g}"]
                                      for a, d, r in EPISODES_MIN},
                "absorbed_bpm_max": max(max(r["absorbed_bpm"]) for r in runs),
                "absorbed_bpm_mean": statistics.fmean(x for r in runs for x in r["absorbed_bpm"]),
                "end_error_bpm_median": statistics.median(r["end_error_bpm"] for r in runs),
                "end_error_bpm_p90_abs": percentile([abs(r["end_error_bpm"]) for r in runs], 90),
            }
    return out


LONG_GAMES = 10
"""Long games per profile and scenario (each lasts about 20 minutes of world time)."""
SESSIONS = 10
"""Scripted sessions per profile and scenario."""


# -- scoring -------------------------------------------------------------------------------------


def _recall(pairs: list[tuple[str, str]]) -> dict[str, float | None]:
    by_truth: Counter[str] = Counter(t for t, _ in pairs)
    right: Counter[str] = Counter(t for t, p in pairs if t == p)
    return {s: (right[s] / by_truth[s] if by_truth[s] else None) for s in STATES}


def _precision(pairs: list[tuple[str, str]]) -> dict[str, float | None]:
    by_pred: Counter[str] = Counter(p for _, p in pairs)
    right: Counter[str] = Counter(p for t, p in pairs if t == p)
    return {s: (right[s] / by_pred[s] if by_pred[s] else None) for s in STATES}


def _right_and_total(pairs: list[tuple[str, str]]) -> tuple[Counter[str], Counter[str]]:
    """Per true state: how many of the (true, read) pairs read it right, and how many there are."""
    return Counter(t for t, p in pairs if t == p), Counter(t for t, _ in pairs)


_MOVE_EVENTS = {FlipBack: ("cards_flipped_back", "flipped_back"), RemovePair: ("pair_removed", "removed")}
"""A move -> the card event vision reports for it, and the situation deliberation makes of it."""


def _follow_up(held_trigger: str | None, act) -> str | None:
    """The situation of a person's act that does what the held round asks (deliberation's
    :data:`FOLLOW_UP`), else None."""
    event, situation = _MOVE_EVENTS.get(type(act.move), (None, None))
    return situation if event is not None and FOLLOW_UP.get(held_trigger) == event else None


def _grid_pairs(g: Game, rule: UserStateRule) -> list[tuple[str, str]]:
    """(true, fused) state at every grid point of ``g``, unknown arousal (sensor lost) read as low."""
    return [(pt.truth, fuse("unknown" if pt.lost else pt.arousal, pt.matched, rule)) for pt in g.points]


def _bootstrap(per_game: list[tuple[Counter[str], Counter[str]]], n: int = 400) -> dict[str, list[float]]:
    """95 % intervals of the per-state recall, resampling whole games (grid points within a
    game are far from independent)."""
    rng = random.Random(0)
    out: dict[str, list[float]] = {}
    for s in STATES:
        stats = []
        for _ in range(n):
            pick = [per_game[rng.randrange(len(per_game))] for _ in per_game]
            total = sum(t[s] for _, t in pick)
            if total:
                stats.append(sum(r[s] for r, _ in pick) / total)
        stats.sort()
        out[s] = [stats[int(0.025 * len(stats))], stats[int(0.975 * len(stats)) - 1]] if stats else []
    return out


AFTER_OUTCOME_S = 2.0
"""Diagnostic: the state fused this long after a round outcome (the heart's response time)."""


def _after_outcomes(g: Game, rule: UserStateRule) -> list[tuple[str, str]]:
    """(true, fused) state at the first grid point ``AFTER_OUTCOME_S`` after each round outcome,
    if no other round ended before it."""
    out = []
    times = g.outcome_times + [math.inf]
    j = 0
    for k, t_out in enumerate(g.outcome_times):
        target = t_out + AFTER_OUTCOME_S
        while j < len(g.points) and g.points[j].t < target:
            j += 1
        if j < len(g.points) and g.points[j].t < times[k + 1]:
            pt = g.points[j]
            out.append((pt.truth, fuse("unknown" if pt.lost else pt.arousal, pt.matched, rule)))
    return out


def score(games: list[Game], rule: UserStateRule | None = None) -> dict[str, Any]:
    """Every figure of the module docstring over ``games``."""
    rule = rule or UserStateRule()
    agree = total = known = 0
    delays: dict[str, list[float]] = {"stressed": [], "excited": []}
    spells: Counter[str] = Counter()
    false_highs = 0
    calm_s = 0.0
    cont: list[tuple[str, str]] = []
    perf_only: list[tuple[str, str]] = []
    outcomes: list[tuple[str, str]] = []
    decisions: list[tuple[str, str]] = []
    reactions: list[tuple[str, str]] = []
    latencies: list[float] = []
    how: Counter[str] = Counter()
    causes: dict[str, Counter[str]] = {s: Counter() for s in STATES}
    after_outcome: list[tuple[str, str]] = []
    already = 0
    per_game: list[tuple[Counter[str], Counter[str]]] = []  # (right, total) per true state
    for g in games:
        outcomes += g.outcomes
        decisions += g.decisions
        reactions += g.reactions
        latencies += g.reaction_latency_s
        how += g.reaction_how
        after_outcome += _after_outcomes(g, rule)
        mine = _grid_pairs(g, rule)
        cont += mine
        per_game.append(_right_and_total(mine))
        prev_high = False
        prev_truth_high = False
        spell_kind = ""
        spell_start = 0.0
        spell_hit = True
        for pt in g.points:
            level = "unknown" if pt.lost else pt.arousal
            pred_high = level == "high"
            truth_high = pt.truth in HIGH
            total += 1
            known += level != "unknown"
            agree += pred_high == truth_high
            if truth_high and not prev_truth_high:
                if not spell_hit:
                    spells[spell_kind + "_missed"] += 1
                spell_kind, spell_start, spell_hit = pt.truth, pt.t, False
                spells[spell_kind] += 1
                if pred_high:  # physio already reads high (a lagging tail): a hit, but no delay
                    already += 1
                    spell_hit = True
            if truth_high and pred_high and not spell_hit:
                spell_hit = True
                delays[spell_kind].append(pt.t - spell_start)
            if not truth_high:
                calm_s += _PERIOD_S
                if pred_high and not prev_high:
                    false_highs += 1
            prev_high, prev_truth_high = pred_high, truth_high
            if pt.cause:
                causes[pt.truth][pt.cause] += 1
            perf_only.append((pt.truth, fuse("unknown", pt.matched, rule)))
        if not spell_hit:
            spells[spell_kind + "_missed"] += 1
    all_delays = delays["stressed"] + delays["excited"]
    n_spells = spells["stressed"] + spells["excited"]
    recall = _recall(cont)
    by_truth = Counter(t for t, _ in cont)
    confusion = Counter(cont)
    return {
        "games": len(games),
        "grid_points": total,
        "arousal_accuracy": agree / total,
        "arousal_known_fraction": known / total,
        "detection_delay_s_p50": statistics.median(all_delays) if all_delays else math.nan,
        "detection_delay_s_p90": percentile(all_delays, 90),
        "hit_rate": (len(all_delays) + already) / n_spells if n_spells else math.nan,
        "stressed_delay_s_p50": statistics.median(delays["stressed"]) if delays["stressed"] else math.nan,
        "excited_delay_s_p50": statistics.median(delays["excited"]) if delays["excited"] else math.nan,
        "stressed_missed": spells["stressed_missed"] / spells["stressed"] if spells["stressed"] else math.nan,
        "excited_missed": spells["excited_missed"] / spells["excited"] if spells["excited"] else math.nan,
        "spells": n_spells,
        "spells_already_high_at_onset": already / n_spells if n_spells else math.nan,
        "false_high_per_min": false_highs / (calm_s / 60.0) if calm_s else math.nan,
        "user_state_accuracy": recall,
        "user_state_ci95": _bootstrap(per_game),
        "user_state_precision": _precision(cont),
        "user_state_overall": sum(t == p for t, p in cont) / len(cont),
        "beats_paper": {s: (recall[s] is not None and recall[s] > PAPER[s]) for s in STATES},
        "confusion": {t: {p: confusion[(t, p)] for p in STATES} for t in STATES},
        "error_causes": {t: {c: (causes[t][c] / by_truth[t] if by_truth[t] else None) for c in CAUSES}
                         for t in STATES},
        "at_decision_accuracy": _recall(decisions),
        "at_decision_ci95": _bootstrap([_right_and_total(g.decisions) for g in games]),
        "beats_paper_at_decisions": {s: (v is not None and v > PAPER[s]) for s, v in _recall(decisions).items()},
        "at_decision_overall": (sum(t == p for t, p in decisions) / len(decisions)) if decisions else math.nan,
        "performance_only_accuracy": _recall(perf_only),
        "at_outcome_accuracy": _recall(outcomes),
        "at_reaction_accuracy": _recall(reactions),
        "at_reaction_precision": _precision(reactions),
        "at_reaction_overall": (sum(t == p for t, p in reactions) / len(reactions)) if reactions else math.nan,
        "reactions": len(reactions),
        "reaction_latency_s_p50": statistics.median(latencies) if latencies else math.nan,
        "reaction_latency_s_p90": percentile(latencies, 90) if latencies else math.nan,
        "reaction_latency_s_mean": statistics.fmean(latencies) if latencies else math.nan,
        "reaction_how": {k: how[k] / sum(how.values()) for k in sorted(how)},
        "after_outcome_accuracy": _recall(after_outcome),
        "truth_share": {s: sum(t == s for t, _ in cont) / len(cont) for s in STATES},
        "game_minutes_median": statistics.median(g.duration_s / 60.0 for g in games) if games else math.nan,
    }


# -- report --------------------------------------------------------------------------------------


def _pct(v: float | None) -> str:
    return "  -  " if v is None or (isinstance(v, float) and math.isnan(v)) else f"{100 * v:5.1f}"


def _num(v: float) -> str:
    return "  - " if math.isnan(v) else f"{v:4.1f}"


def report(results: dict[str, dict[str, Any]]) -> None:
    """Print the tables."""
    grid = {k: v for k, v in results.items() if not k.startswith("settle_")}
    print("\nArousal detection (2 Hz grid points after the baseline; truth high = stressed or excited)")
    print(f"{'variant':20} {'acc %':>6} {'delay p50 s':>11} {'p90 s':>6} {'hit %':>6} {'high at onset %':>15} "
          f"{'stress p50':>10} {'excite p50':>10} {'false high/min':>14}")
    for name, r in grid.items():
        print(f"{name:20} {_pct(r['arousal_accuracy']):>6} {_num(r['detection_delay_s_p50']):>11} "
              f"{_num(r['detection_delay_s_p90']):>6} {_pct(r['hit_rate']):>6} "
              f"{_pct(r['spells_already_high_at_onset']):>15} {_num(r['stressed_delay_s_p50']):>10} "
              f"{_num(r['excited_delay_s_p50']):>10} {r['false_high_per_min']:14.2f}")
    print("\nUser-state accuracy per true state (recall, %): physio + performance, fused at every grid point")
    head = " ".join(f"{s:>9}" for s in STATES)
    print(f"{'variant':20} {head} {'overall':>8}  beats paper (every state)")
    print(f"{'paper (2012)':20} " + " ".join(f"{100 * PAPER[s]:9.1f}" for s in STATES) + f" {'':>8}")
    for name, r in grid.items():
        acc = r["user_state_accuracy"]
        beats = r["beats_paper"]
        print(f"{name:20} " + " ".join(f"{_pct(acc[s]):>9}" for s in STATES)
              + f" {_pct(r['user_state_overall']):>8}  {'yes' if all(beats.values()) else 'no'} "
              + "(" + ", ".join(s for s in STATES if beats[s]) + ")")
    d = results["default"]
    ci = d["user_state_ci95"]
    print("  default, 95% interval over games: " + ", ".join(
        f"{s} {100 * ci[s][0]:.1f}-{100 * ci[s][1]:.1f}" for s in STATES if ci[s]))
    print("\nThe default pipeline: confusion (rows: true state; columns: fused state; grid points)")
    print(f"  {'':10} " + " ".join(f"{s:>9}" for s in STATES))
    for t in STATES:
        print(f"  {t:10} " + " ".join(f"{d['confusion'][t][p]:9d}" for p in STATES))
    print("  errors by cause, % of the true state's points (" + ", ".join(CAUSES) + "):")
    for t in STATES:
        print(f"  {t:10} " + " ".join(f"{c} {_pct(d['error_causes'][t][c]).strip()}" for c in CAUSES))
    print("\nThe default pipeline, other readings of the same games (recall %):")
    for label, key in [("at robot decisions", "at_decision_accuracy"),
                       ("at round outcomes", "at_outcome_accuracy"),
                       (f"{AFTER_OUTCOME_S:g} s after outcomes", "after_outcome_accuracy"),
                       ("performance only", "performance_only_accuracy"),
                       ("precision (continuous)", "user_state_precision")]:
        print(f"  {label:24} " + " ".join(f"{s} {_pct(d[key][s]).strip()}" for s in STATES))
    print("  share of time in each true state: "
          + ", ".join(f"{s} {100 * v:.1f}%" for s, v in d["truth_share"].items()))
    print(f"\nAt the robot's decisions (recall %): every decision, and its reactions to rounds; the reaction "
          f"held by deliberation's outcome_settle_s (default {SETTLE_S:g} s) or chosen at once")
    print(f"{'variant':22} {'all decisions':>36}   {'round reactions':>36} {'latency p50/p90/mean s':>23}  how")
    head = " ".join(f"{s[:8]:>8}" for s in STATES)
    print(f"{'':22} {head}   {head}")
    print(f"{'paper (2012)':22} " + " ".join(f"{100 * PAPER[s]:8.1f}" for s in STATES))
    for name, r in results.items():
        if not (name.startswith(("settle_", "default", "lagcomp", "fitted"))):
            continue
        dec, rea = r["at_decision_accuracy"], r["at_reaction_accuracy"]
        print(f"{name:22} " + " ".join(f"{_pct(dec[s]):>8}" for s in STATES) + "   "
              + " ".join(f"{_pct(rea[s]):>8}" for s in STATES)
              + f" {_num(r['reaction_latency_s_p50']):>7}/{_num(r['reaction_latency_s_p90'])}/"
              f"{_num(r['reaction_latency_s_mean'])}  "
              + ", ".join(f"{k} {100 * v:.0f}%" for k, v in r["reaction_how"].items()))


def run(games_per_profile: int, profiles: list[str], variants: tuple[Variant, ...] = VARIANTS,
        progress: Callable[[str], None] | None = None, seed_offset: int = 0) -> dict[str, dict[str, Any]]:
    """Play and score every variant on the same seeds (profile ``k``, game ``i``: seed
    ``1000 * k + seed_offset + i``)."""
    if seed_offset < 0 or seed_offset + games_per_profile > 1000:
        raise ValueError("seed_offset + games per profile must stay within 0..1000")
    loaded = [load_profile(p) for p in profiles]
    out: dict[str, dict[str, Any]] = {}
    for v in variants:
        t0 = time.perf_counter()
        games = [play_game(p, 1000 * k + seed_offset + seed, v)
                 for k, p in enumerate(loaded) for seed in range(games_per_profile)]
        out[v.name] = score(games) | {"note": v.note, "sensor": v.sensor,
                                      "pipeline": v.pipeline.model_dump(mode="json"),
                                      "seconds": round(time.perf_counter() - t0, 2)}
        if progress:
            progress(f"{v.name}: {len(games)} games in {out[v.name]['seconds']} s")
    return out


# -- the fitted arousal model: training logs and the held-out evaluation ------------------------

TRAIN_SEED_OFFSET = 600
"""Seeds of the fitted model's training games (``1000 k + 600 + i``), disjoint from the
benchmark's evaluation blocks at offsets 0, 200 and 400 (25 games each)."""
TRAIN_GAMES = 100
EVAL_OFFSETS = (0, 200, 400)
DEFAULT_VARIANT = VARIANTS[1]
HEART_FEATURES = frozenset({"delta", "delta_mean_2s", "slope_4s", "delta_x_matched"})
"""The compact design's heart-rate inputs; the others (but ``bias`` and ``matched``) are game context."""
CONTEXT_FEATURES = frozenset(COMPACT) - HEART_FEATURES - {"bias", "matched"}


def arousal_log(games_per_profile: int, profiles: list[str], seed_offset: int = TRAIN_SEED_OFFSET,
                variant: Variant = DEFAULT_VARIANT, only: frozenset[str] | None = None) -> list[dict[str, Any]]:
    """Labelled rows for the fitted arousal model (:func:`services.deliberation.arousal_model.fit_arousal`):
    the stand-in robot runs ``variant`` (default: the paper's rule, as a deployment would while
    collecting its first self-reports) and every valid grid point, and every decision, gives
    the estimator's features with the truth's arousal. Seeds as in :func:`run` (``only``: play
    just those profiles, with their seeds unchanged)."""
    if seed_offset < 0 or seed_offset + games_per_profile > 1000:
        raise ValueError("seed_offset + games per profile must stay within 0..1000")
    rows: list[dict[str, Any]] = []
    for k, name in enumerate(profiles):
        if only is not None and name not in only:
            continue
        p = load_profile(name)
        for i in range(games_per_profile):
            play_game(p, 1000 * k + seed_offset + i, variant, log=rows)
    return rows


def write_arousal_log(path: str, rows: list[dict[str, Any]], header: dict[str, Any]) -> None:
    """JSON lines: a header, then the rows (``brian physio fit-arousal`` reads them)."""
    with open(path, "w", encoding="utf-8") as f:
        f.write(json.dumps({"type": "header", "features": list(FEATURES)} | header) + "\n")
        for r in rows:
            f.write(json.dumps(r) + "\n")


def fit_in_two_rounds(profiles: list[str], train_games: int = TRAIN_GAMES, only: frozenset[str] | None = None,
                      design: str = "binned", rule_rows: list[dict[str, Any]] | None = None,
                      ) -> tuple[ArousalParams, ArousalParams]:
    """The fitting procedure: fit on the training games played by the rule robot (round 1),
    play the same training seeds again with the round-1 model driving the robot, and refit on
    both logs (round 2; the robot's reading changes what it does and so what the person feels,
    so the model is refitted on the games it produces too). Returns (round 1, round 2).

    ``rule_rows``: the rule robot's log of these games (:func:`arousal_log`), if already made.
    """
    rows = list(rule_rows) if rule_rows is not None else arousal_log(train_games, profiles, only=only)
    first = fit_arousal(rows, provenance={"round": 1}, design=design)  # type: ignore[arg-type]
    rows += arousal_log(train_games, profiles, variant=dataclasses.replace(DEFAULT_VARIANT, arousal_params=first),
                        only=only)
    return first, fit_arousal(rows, provenance=_provenance(profiles, train_games, only),
                              design=design)  # type: ignore[arg-type]


def _provenance(profiles: list[str], train_games: int, only: frozenset[str] | None) -> dict[str, Any]:
    return {"round": 2, "fitted_on": "the project's simulated people (benchmarks/physio.py), not self-reports",
            "profiles": [p for p in profiles if only is None or p in only], "games_per_profile": train_games,
            "seed_offset": TRAIN_SEED_OFFSET, "labels": "SimulatedPerson.true_state (high = excited or stressed)",
            "regenerate": "python -m benchmarks.physio --fit-arousal services/deliberation/arousal_fitted.json"}


def _block(profiles: list[str], offset: int, n: int, variant: Variant, only: str | None = None) -> list[Game]:
    return [play_game(load_profile(name), 1000 * k + offset + i, variant)
            for k, name in enumerate(profiles) if only is None or name == only for i in range(n)]


def _per_game(g: Game, kind: str) -> tuple[Counter[str], Counter[str]]:
    return _right_and_total(g.decisions if kind == "decisions" else _grid_pairs(g, UserStateRule()))


def _paired_diff_ci(a: list[Game], b: list[Game], kind: str, n: int = 400) -> dict[str, list[float]]:
    """95 % interval of recall(b) - recall(a) per state, resampling seeds (game i of ``a`` and
    of ``b`` share a seed: the same person and deal, though the games part once the robots do)."""
    pa, pb = [_per_game(g, kind) for g in a], [_per_game(g, kind) for g in b]
    rng = random.Random(0)

    def recall_diff(s: str) -> Callable[[list[int]], float | None]:
        def diff(idx: list[int]) -> float | None:
            ta, tb = sum(pa[i][1][s] for i in idx), sum(pb[i][1][s] for i in idx)
            return sum(pb[i][0][s] for i in idx) / tb - sum(pa[i][0][s] for i in idx) / ta if ta and tb else None
        return diff

    return {s: _resampled_ci(len(pa), recall_diff(s), rng, n) for s in STATES}


def _resampled_ci(count: int, diff: Callable[[list[int]], float | None], rng: random.Random,
                  n: int = 400) -> list[float]:
    """95 % interval of ``diff`` over ``n`` resamplings of ``count`` paired games (a resample
    ``diff`` cannot score, returning None, is left out)."""
    diffs = []
    for _ in range(n):
        d = diff([rng.randrange(count) for _ in range(count)])
        if d is not None:
            diffs.append(d)
    diffs.sort()
    return [diffs[int(0.025 * len(diffs))], diffs[int(0.975 * len(diffs)) - 1]] if diffs else []


def _compare(rule_games: list[Game], fitted_games: list[Game]) -> dict[str, Any]:
    r, f = score(rule_games), score(fitted_games)
    keep = ("user_state_accuracy", "user_state_ci95", "at_decision_accuracy", "at_decision_ci95",
            "arousal_accuracy", "false_high_per_min", "reaction_latency_s_p50")
    return {"rule": {k: r[k] for k in keep}, "fitted": {k: f[k] for k in keep},
            "diff_ci95": {"grid": _paired_diff_ci(rule_games, fitted_games, "grid"),
                          "decisions": _paired_diff_ci(rule_games, fitted_games, "decisions")}}


def fitted_evaluation(profiles: list[str], train_games: int = TRAIN_GAMES, eval_games: int = 25,
                      progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The fitted arousal model against the rule, on data it was not fitted on.

    Fitted by :func:`fit_in_two_rounds` on ``train_games`` per profile at
    :data:`TRAIN_SEED_OFFSET` (the default people); scored with the rule and with the fitted
    model driving the stand-in robot on the blocks at :data:`EVAL_OFFSETS`: on the default
    people, on the two person-model sensitivities (fitted on the default people only), for the
    compact design with other threshold choices and feature ablations, and leaving each profile
    out of the fit in turn (tested on that profile alone). ``decision`` applies :func:`_adopt`.
    """
    say = progress or (lambda m: None)
    rows = arousal_log(train_games, profiles)
    first, final = fit_in_two_rounds(profiles, train_games, rule_rows=rows)
    _, compact = fit_in_two_rounds(profiles, train_games, design="compact", rule_rows=rows)
    say(f"fitted in two rounds on {train_games} games per profile at offset {TRAIN_SEED_OFFSET}")
    params = {"default": final, "round_1_only": first, "compact": compact,
              "compact_round_1_thresholds_on_grid": fit_arousal(rows, thresholds_on="grid", design="compact"),
              "compact_round_1_thresholds_on_decisions": fit_arousal(rows, thresholds_on="decisions",
                                                                     design="compact"),
              "compact_round_1_heart_only": fit_arousal(rows, exclude=CONTEXT_FEATURES, design="compact"),
              "compact_round_1_context_only": fit_arousal(rows, exclude=HEART_FEATURES, design="compact")}
    sens = {v.name: v for v in VARIANTS if v.name in ("person_feels_5bpm", "person_slow_heart")}
    out: dict[str, Any] = {"params": final.model_dump(mode="json"), "blocks": {}, "lopo": {}}
    for off in EVAL_OFFSETS:
        block: dict[str, Any] = {}
        rule = _block(profiles, off, eval_games, DEFAULT_VARIANT)
        for on, pr in params.items():
            fitted = _block(profiles, off, eval_games, dataclasses.replace(DEFAULT_VARIANT, arousal_params=pr))
            block[on] = _compare(rule, fitted)
        for name, v in sens.items():
            block[name] = _compare(_block(profiles, off, eval_games, v),
                                   _block(profiles, off, eval_games, dataclasses.replace(v, arousal_params=final)))
        out["blocks"][off] = block
        say(f"block {off} done")
    for held in profiles:
        _, pr = fit_in_two_rounds(profiles, train_games, only=frozenset(profiles) - {held})
        res: dict[str, Any] = {"params": pr.model_dump(mode="json")}
        rule_all: list[Game] = []
        fitted_all: list[Game] = []
        for off in EVAL_OFFSETS:
            a = _block(profiles, off, eval_games, DEFAULT_VARIANT, only=held)
            b = _block(profiles, off, eval_games, dataclasses.replace(DEFAULT_VARIANT, arousal_params=pr), only=held)
            res[off] = _compare(a, b)
            rule_all += a
            fitted_all += b
        res["pooled"] = _compare(rule_all, fitted_all)
        out["lopo"][held] = res
        say(f"leave-one-profile-out {held} done")
    out["decision"] = _adopt(out)
    return out


def _adopt(out: dict[str, Any]) -> dict[str, Any]:
    """Requirement for the fitted model to become the default: at the robot's decisions it beats
    the paper on every state in every block, and no state (at decisions or grid points) is
    worse than the rule beyond noise (the paired 95 % interval of the difference below 0)."""
    beats, worse = [], []
    for off, block in out["blocks"].items():
        d = block["default"]
        for s in STATES:
            v = d["fitted"]["at_decision_accuracy"][s]
            if v is None or v <= PAPER[s]:
                beats.append(f"decisions {s} block {off}: {_pct(v).strip()} <= {100 * PAPER[s]:.1f}")
            for kind in ("decisions", "grid"):
                ci = d["diff_ci95"][kind][s]
                if ci and ci[1] < 0:
                    worse.append(f"{kind} {s} block {off}: {100 * ci[0]:+.1f} to {100 * ci[1]:+.1f} points")
    return {"adopt": not beats and not worse, "misses_paper": beats, "worse_than_rule": worse}


def _paired(a: list[Game], b: list[Game]) -> dict[str, Any]:
    """Figures of two readings of the same seeds (``a`` fixed, ``b`` tracking) and the paired
    95 % interval of their per-state difference (b - a)."""
    keep = ("arousal_accuracy", "false_high_per_min", "user_state_accuracy", "at_decision_accuracy",
            "game_minutes_median")
    ra, rb = score(a), score(b)
    return {"fixed": {k: ra[k] for k in keep}, "tracking": {k: rb[k] for k in keep},
            "diff_ci95": {"grid": _paired_diff_ci(a, b, "grid"), "decisions": _paired_diff_ci(a, b, "decisions")},
            "arousal_accuracy_diff_ci95": _paired_arousal_ci(a, b),
            "mean_recall": {"fixed": _mean_recall(a), "tracking": _mean_recall(b)},
            "mean_recall_diff_ci95": _paired_mean_recall_ci(a, b)}


def _mean_recall(games: list[Game]) -> float:
    """The four states' grid-point recalls, averaged (each state counts the same, whatever its
    share of the time; states a set of games never reaches are left out)."""
    return _mean_of([_per_game(g, "grid") for g in games], range(len(games)))


def _mean_of(per: list[tuple[Counter[str], Counter[str]]], pick: Iterable[int]) -> float:
    pick = list(pick)
    recalls = []
    for s in STATES:
        total = sum(per[i][1][s] for i in pick)
        if total:
            recalls.append(sum(per[i][0][s] for i in pick) / total)
    return statistics.fmean(recalls) if recalls else math.nan


def _paired_mean_recall_ci(a: list[Game], b: list[Game], n: int = 400) -> list[float]:
    """95 % interval of :func:`_mean_recall` (b) - (a), resampling seeds."""
    pa, pb = [_per_game(g, "grid") for g in a], [_per_game(g, "grid") for g in b]

    def diff(idx: list[int]) -> float | None:
        d = _mean_of(pb, idx) - _mean_of(pa, idx)
        return None if math.isnan(d) else d

    return _resampled_ci(len(pa), diff, random.Random(0), n)


def _paired_arousal_ci(a: list[Game], b: list[Game], n: int = 400) -> list[float]:
    """95 % interval of arousal_accuracy(b) - arousal_accuracy(a), resampling seeds."""
    def agree(g: Game) -> tuple[int, int]:
        return sum(("high" if not p.lost and p.arousal == "high" else "low") == ("high" if p.truth in HIGH else "low")
                   for p in g.points), len(g.points)

    pa, pb = [agree(g) for g in a], [agree(g) for g in b]

    def diff(idx: list[int]) -> float | None:
        ta, tb = sum(pa[i][1] for i in idx), sum(pb[i][1] for i in idx)
        return sum(pb[i][0] for i in idx) / tb - sum(pa[i][0] for i in idx) / ta if ta and tb else None

    return _resampled_ci(len(pa), diff, random.Random(0), n)


def tracking_evaluation(profiles: list[str], games: int = 25, long_games: int = LONG_GAMES,
                        tracking: PipelineConfig | None = None,
                        progress: Callable[[str], None] | None = None) -> dict[str, Any]:
    """The tracking baseline against the fixed one, paired on the same seeds: the standard games
    in the blocks at :data:`EVAL_OFFSETS`, and the long games of every :data:`LONG_SCENARIOS`,
    each read by the rule and by deliberation's fitted model. ``decision`` applies
    :func:`_adopt_tracking`."""
    say = progress or (lambda m: None)
    fixed, track = BASELINE_MODES["fixed"], tracking or BASELINE_MODES["tracking"]
    out: dict[str, Any] = {"tracking": track.model_dump(mode="json"), "blocks": {}, "long": {}}
    for off in EVAL_OFFSETS:
        out["blocks"][off] = {
            model: _paired(_block(profiles, off, games, Variant("fixed", fixed, arousal_model=model)),
                           _block(profiles, off, games, Variant("tracking", track, arousal_model=model)))
            for model in ("rule", "fitted")}
        say(f"block {off} done")
    for name, _, fields in LONG_SCENARIOS:
        out["long"][name] = {
            model: _paired(_block(profiles, 0, long_games, Variant("fixed", fixed, slow_play=LONG_SLOW_PLAY,
                                                                  arousal_model=model, **fields)),
                           _block(profiles, 0, long_games, Variant("tracking", track, slow_play=LONG_SLOW_PLAY,
                                                                  arousal_model=model, **fields)))
            for model in ("rule", "fitted")}
        say(f"long games, {name} done")
    out["decision"] = _adopt_tracking(out)
    return out


def _adopt_tracking(out: dict[str, Any]) -> dict[str, Any]:
    """Requirement for the tracking baseline to become the default, read by deliberation's
    default estimator (``fitted``): in the standard games of every block no state, at
    decisions or grid points, is worse than with the fixed baseline beyond noise (the paired
    95 % interval of the difference below 0); in the long games the four states' recalls at
    grid points, averaged, are better beyond noise in every scenario where the resting rate
    moves (all but ``own``) and not worse beyond noise in ``own``. Not per state there: with a
    drifting rate the fixed baseline reads nearly everything high (or low), so one state's
    recall is high for no merit; nor arousal accuracy: a slow game is calm nine points in ten,
    so it rewards reading low. The rule's differences are listed, not required."""
    model = DeliberationSettings().arousal.model
    worse, not_better, rule_worse = [], [], []

    def below(c: dict[str, Any], where: str, into: list[str]) -> None:
        for kind in ("grid", "decisions"):
            for s, ci in c["diff_ci95"][kind].items():
                if ci and ci[1] < 0:
                    into.append(f"{where} {kind} {s}: {100 * ci[0]:+.1f} to {100 * ci[1]:+.1f} points")

    for off, block in out["blocks"].items():
        below(block[model], f"block {off}", worse)
        below(block["rule"], f"block {off}", rule_worse)
    for name, c in out["long"].items():
        lo, hi = c[model]["mean_recall_diff_ci95"]
        if hi < 0:
            worse.append(f"long {name} mean recall: {100 * lo:+.1f} to {100 * hi:+.1f} points")
        if name != "own" and lo <= 0:
            not_better.append(f"long {name} mean recall: {100 * lo:+.1f} to {100 * hi:+.1f} points")
        lo, hi = c["rule"]["mean_recall_diff_ci95"]
        if hi < 0:
            rule_worse.append(f"long {name} mean recall: {100 * lo:+.1f} to {100 * hi:+.1f} points")
    return {"reader": model, "adopt": not worse and not not_better, "worse_than_fixed": worse,
            "not_better_where_rest_moves": not_better, "rule_worse_than_fixed": rule_worse}


def report_tracking(out: dict[str, Any]) -> None:
    """Print the paired comparison's tables."""
    head = " ".join(f"{s[:6]:>6}" for s in STATES)

    def rows(label: str, c: dict[str, Any]) -> None:
        for mode in ("fixed", "tracking"):
            r = c[mode]
            g, d = r["user_state_accuracy"], r["at_decision_accuracy"]
            print(f"  {label + ' ' + mode:34} {_pct(r['arousal_accuracy']):>6} {r['false_high_per_min']:6.2f}  "
                  + " ".join(f"{_pct(g[s]):>6}" for s in STATES) + "  |" + " ".join(f"{_pct(d[s]):>6}" for s in STATES))
        for kind in ("grid", "decisions"):
            print(f"    tracking - fixed, paired 95% ({kind}): " + ", ".join(
                f"{s[:3]} {100 * v[0]:+.1f}..{100 * v[1]:+.1f}" for s, v in c["diff_ci95"][kind].items() if v))
        lo, hi = c["arousal_accuracy_diff_ci95"]
        m = c["mean_recall"]
        print(f"    tracking - fixed, paired 95% (arousal accuracy): {100 * lo:+.1f}..{100 * hi:+.1f}; "
              f"mean recall {_pct(m['fixed']).strip()} -> {_pct(m['tracking']).strip()}, paired 95% "
              + "{:+.1f}..{:+.1f}".format(*(100 * x for x in c["mean_recall_diff_ci95"])))

    print("\nTracking vs fixed baseline, paired on the same seeds (recall %): grid points | at decisions")
    print(f"  {'':34} {'acc %':>6} {'fh/min':>6}  {head}  |{head}")
    for off, block in out["blocks"].items():
        for model, c in block.items():
            rows(f"block {off} {model}", c)
    for name, block in out["long"].items():
        for model, c in block.items():
            rows(f"long {name} {model}", c)
    d = out["decision"]
    _print_decision(f"Tracking becomes the default (read by {d['reader']})", d,
                    (("worse_than_fixed", "worse than fixed"),
                     ("not_better_where_rest_moves", "not better where the resting rate moves"),
                     ("rule_worse_than_fixed", "(rule) worse than fixed")))


SWEEP_BASELINE: tuple[tuple[str, dict[str, Any]], ...] = (
    ("baseline_tau_s", {"baseline_tau_s": 30.0}), ("baseline_tau_s", {"baseline_tau_s": 120.0}),
    ("baseline_tau_s", {"baseline_tau_s": 240.0}),
    ("baseline_gate_bpm", {"baseline_gate_bpm": 3.0}), ("baseline_gate_bpm", {"baseline_gate_bpm": 4.0}),
    ("baseline_track_after_s", {"baseline_track_after_s": 0.0}),
    ("baseline_track_after_s", {"baseline_track_after_s": 150.0}),
    ("baseline_track_after_s", {"baseline_track_after_s": 600.0}),
    ("baseline_max_rise_bpm_per_min", {"baseline_max_rise_bpm_per_min": 0.5}),
    ("baseline_max_rise_bpm_per_min", {"baseline_max_rise_bpm_per_min": 3.0}),
    ("baseline_max_fall_bpm_per_min", {"baseline_max_fall_bpm_per_min": 1.0}),
)
"""The tracking baseline's parameters, varied one at a time around the defaults."""


def baseline_sweep(profiles: list[str], games: int, long_games: int, sessions: int,
                   progress: Callable[[str], None] | None = None) -> dict[str, dict[str, Any]]:
    """The fixed baseline, the tracking defaults and :data:`SWEEP_BASELINE`, each on the standard
    games (block 0), the long games and the scripted sessions; standard and long games read by
    the rule and by the fitted model."""
    configs = dict(BASELINE_MODES)
    for _, change in SWEEP_BASELINE:
        configs[",".join(f"{k.removeprefix('baseline_')}={v:g}" for k, v in change.items())] = \
            PipelineConfig(baseline="tracking", **change)
    keep = ("arousal_accuracy", "false_high_per_min", "user_state_accuracy", "at_decision_accuracy")
    out: dict[str, dict[str, Any]] = {}
    for label, cfg in configs.items():
        t0 = time.perf_counter()
        row: dict[str, Any] = {"pipeline": cfg.model_dump(mode="json")}
        for model in ("rule", "fitted"):
            r = score(_block(profiles, 0, games, Variant(label, cfg, arousal_model=model)))
            row[f"standard_{model}"] = {k: r[k] for k in keep}
            for name, _, fields in LONG_SCENARIOS:
                r = score(_block(profiles, 0, long_games,
                                 Variant(label, cfg, slow_play=LONG_SLOW_PLAY, arousal_model=model, **fields)))
                row[f"long_{name}_{model}"] = {k: r[k] for k in keep}
        row["sessions"] = {k.rsplit("_", 1)[0]: v for k, v in run_sessions(profiles, sessions, {"m": cfg}).items()}
        out[label] = row
        if progress:
            progress(f"{label}: {time.perf_counter() - t0:.0f} s")
    return out


def report_sweep(out: dict[str, dict[str, Any]]) -> None:
    """Print the parameter sweep: arousal accuracy and stressed recall (grid points) of the
    standard and long games, by the rule / the fitted model; calm and response points read high
    in the scripted sessions."""
    longs = [name for name, _, _ in LONG_SCENARIOS]
    scen = [name for name, _, _ in SESSION_SCENARIOS]
    print("\nTracking baseline, one parameter at a time (arousal accuracy % / stressed recall %, rule | fitted; "
          "sessions: calm high % / responses high %)")
    print(f"{'':26} {'standard':>23} " + " ".join(f"{'long ' + n:>23}" for n in longs) + "  "
          + " ".join(f"{'sessions ' + n:>19}" for n in scen))

    def cell(r: dict[str, Any]) -> str:
        return f"{_pct(r['arousal_accuracy']).strip()}/{_pct(r['user_state_accuracy']['stressed']).strip()}"

    for label, row in out.items():
        parts = [f"{cell(row['standard_rule'])} | {cell(row['standard_fitted'])}"]
        parts += [f"{cell(row[f'long_{n}_rule'])} | {cell(row[f'long_{n}_fitted'])}" for n in longs]
        ses = [_pct(row["sessions"][n]["calm_high"]).strip() + "/" + _pct(row["sessions"][n]["episode_high"]).strip()
               for n in scen]
        print(f"{label:26} " + " ".join(f"{p:>23}" for p in parts) + "  " + " ".join(f"{x:>19}" for x in ses))


def report_long(results: dict[str, dict[str, Any]]) -> None:
    """Print the long games' table (rows ``long_*``)."""
    print(f"\nLong games: slow players ({LONG_SLOW_PLAY:g}x slower), fixed vs tracking baseline; "
          "grid points | at decisions (recall %)")
    head = " ".join(f"{s[:6]:>6}" for s in STATES)
    print(f"{'variant':34} {'min':>4} {'acc %':>6} {'fh/min':>6} {'hit %':>6}  {head}  |{head}")
    for name, r in results.items():
        g, d = r["user_state_accuracy"], r["at_decision_accuracy"]
        print(f"{name:34} {r['game_minutes_median']:4.0f} {_pct(r['arousal_accuracy']):>6} "
              f"{r['false_high_per_min']:6.2f} {_pct(r['hit_rate']):>6}  "
              + " ".join(f"{_pct(g[s]):>6}" for s in STATES) + "  |"
              + " ".join(f"{_pct(d[s]):>6}" for s in STATES))


def report_sessions(results: dict[str, dict[str, Any]]) -> None:
    """Print the scripted long sessions' table."""
    eps = " ".join(f"{f'{a:g}m +{r:g} {d:g}m':>12}" for a, d, r in EPISODES_MIN)
    print(f"\nScripted {SESSION_MIN:g}-minute sessions with sustained responses (% of grid points read high; "
          "baseline moved over a response, bpm; baseline - resting rate at the end, bpm)")
    print(f"{'scenario, baseline':22} {'calm':>6} {'responses':>9} {eps}  {'moved mean/max':>14} "
          f"{'end err p50/p90|.|':>18}")
    for name, r in results.items():
        each = " ".join(f"{_pct(v):>12}" for v in r["episode_high_each"].values())
        print(f"{name:22} {_pct(r['calm_high']):>6} {_pct(r['episode_high']):>9} {each}  "
              f"{r['absorbed_bpm_mean']:6.2f}/{r['absorbed_bpm_max']:5.2f}   "
              f"{r['end_error_bpm_median']:+6.2f}/{r['end_error_bpm_p90_abs']:5.2f}")


def report_fitted(out: dict[str, Any]) -> None:
    """Print the held-out evaluation's tables."""
    def row(label: str, r: dict[str, Any]) -> str:
        g, d = r["user_state_accuracy"], r["at_decision_accuracy"]
        return (f"  {label:30} " + " ".join(f"{_pct(g[s]):>6}" for s in STATES) + "  |"
                + " ".join(f"{_pct(d[s]):>6}" for s in STATES))

    head = " ".join(f"{s[:6]:>6}" for s in STATES)
    print(f"\nFitted arousal model vs the rule, held-out seeds (recall %): grid points | at decisions")
    print(f"  {'':30} {head}  |{head}")
    print(f"  {'paper (2012)':30} " + " ".join(f"{100 * PAPER[s]:6.1f}" for s in STATES) + "  |"
          + " ".join(f"{100 * PAPER[s]:6.1f}" for s in STATES))
    for off, block in out["blocks"].items():
        for name, c in block.items():
            if name == "default":
                print(row(f"block {off} rule", c["rule"]))
            print(row(f"block {off} fitted" + ("" if name == "default" else f" [{name}]"), c["fitted"]))
            if name.startswith("person_"):
                print(row(f"block {off} rule [{name}]", c["rule"]))
        ci = block["default"]
        for who in ("rule", "fitted"):
            print(f"    {who} 95% grid: " + ", ".join(
                f"{s[:3]} {100 * ci[who]['user_state_ci95'][s][0]:.1f}-{100 * ci[who]['user_state_ci95'][s][1]:.1f}"
                for s in STATES if ci[who]["user_state_ci95"][s])
                + "; decisions: " + ", ".join(
                f"{s[:3]} {100 * ci[who]['at_decision_ci95'][s][0]:.1f}-{100 * ci[who]['at_decision_ci95'][s][1]:.1f}"
                for s in STATES if ci[who]["at_decision_ci95"][s]))
        for kind in ("grid", "decisions"):
            print(f"    fitted - rule, paired 95% ({kind}): " + ", ".join(
                f"{s[:3]} {100 * v[0]:+.1f}..{100 * v[1]:+.1f}" for s, v in ci["diff_ci95"][kind].items() if v))
    print("\nLeave one profile out (fitted on the other three; tested on it, blocks pooled):")
    print(f"  {'':30} {head}  |{head}")
    for held, res in out["lopo"].items():
        print(row(f"{held[:22]} rule", res["pooled"]["rule"]))
        print(row(f"{held[:22]} fitted", res["pooled"]["fitted"]))
        for kind in ("grid", "decisions"):
            print(f"    fitted - rule, paired 95% ({kind}): " + ", ".join(
                f"{s[:3]} {100 * v[0]:+.1f}..{100 * v[1]:+.1f}" for s, v in res["pooled"]["diff_ci95"][kind].items() if v))
    _print_decision("Becomes the default", out["decision"],
                    (("misses_paper", "misses the paper"), ("worse_than_rule", "worse than the rule")))


def _print_decision(heading: str, decision: dict[str, Any], reasons: tuple[tuple[str, str], ...]) -> None:
    """A default decision: adopted or not, then each reason against it under its label."""
    print(f"\n{heading}: {'yes' if decision['adopt'] else 'no'}")
    for key, label in reasons:
        for m in decision[key]:
            print(f"  {label}: {m}")


def _clean(obj: Any) -> Any:
    """JSON-ready: NaN (no spell of a kind, say) becomes null, floats are rounded."""
    if isinstance(obj, dict):
        return {str(k): _clean(v) for k, v in obj.items()}
    if isinstance(obj, (list, tuple)):
        return [_clean(v) for v in obj]
    if isinstance(obj, float):
        return None if math.isnan(obj) or math.isinf(obj) else round(obj, 5)
    return obj


def main(argv: list[str] | None = None) -> int:
    """Run the benchmark; print the tables, then one JSON line."""
    ap = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    ap.add_argument("--games", type=int, default=25, help="games per person profile (default 25)")
    ap.add_argument("--quick", action="store_true", help="5 games per profile")
    ap.add_argument("--profiles", default=",".join(available_profiles()), help="comma-separated profile names")
    ap.add_argument("--seed-offset", type=int, default=0,
                    help="first game seed within each profile's block of 1000 (default 0)")
    ap.add_argument("--arousal-log", metavar="OUT",
                    help="write the fitted arousal model's labelled training log (JSON lines) for --games games "
                         "per profile at --seed-offset (the rule robot) and exit")
    ap.add_argument("--fitted-eval", action="store_true",
                    help="fit the arousal model on the training seeds and compare it with the rule on the "
                         "held-out blocks, leaving each profile out, and on the sensitivities; then exit")
    ap.add_argument("--arousal-params", metavar="FILE",
                    help="with --arousal-log: the robot reads arousal with this fitted model instead of the rule")
    ap.add_argument("--fit-arousal", metavar="OUT",
                    help="fit the arousal model by the documented procedure (two rounds on --train-games games "
                         f"per profile at seed offset {TRAIN_SEED_OFFSET}) and write its parameters to OUT")
    ap.add_argument("--train-games", type=int, default=TRAIN_GAMES,
                    help=f"training games per profile for --fitted-eval (default {TRAIN_GAMES})")
    ap.add_argument("--long-games", type=int, default=LONG_GAMES,
                    help=f"long games (slow players) per profile and scenario (default {LONG_GAMES}; 0: none)")
    ap.add_argument("--sessions", type=int, default=SESSIONS,
                    help=f"scripted long sessions per profile and scenario (default {SESSIONS}; 0: none)")
    ap.add_argument("--tracking-eval", action="store_true",
                    help="compare the tracking baseline with the fixed one, paired on the same seeds, on the "
                         "three blocks of standard games and on the long games; then exit")
    ap.add_argument("--baseline-sweep", action="store_true",
                    help="vary the tracking baseline's parameters one at a time around the defaults, on the "
                         "standard games, the long games and the scripted sessions; print the table and exit")
    args = ap.parse_args(argv)
    n = 5 if args.quick else args.games
    profiles = [p for p in args.profiles.split(",") if p]
    if args.fit_arousal:
        _, params = fit_in_two_rounds(profiles, args.train_games)
        save_params(params, args.fit_arousal)
        print(f"{args.fit_arousal}: fitted on {params.provenance['grid_rows']} grid and "
              f"{params.provenance['decision_rows']} decision rows", file=sys.stderr)
        return 0
    if args.arousal_log:
        robot = DEFAULT_VARIANT
        if args.arousal_params:
            robot = dataclasses.replace(DEFAULT_VARIANT, arousal_params=load_params(args.arousal_params))
        rows = arousal_log(n, profiles, args.seed_offset, variant=robot)
        write_arousal_log(args.arousal_log, rows, {"source": "benchmarks.physio", "profiles": profiles,
                                                   "games_per_profile": n, "seed_offset": args.seed_offset,
                                                   "robot": args.arousal_params or "rule",
                                                   "label": "simulated true arousal"})
        print(f"{args.arousal_log}: {len(rows)} rows", file=sys.stderr)
        return 0
    if args.fitted_eval:
        out = fitted_evaluation(profiles, args.train_games, n, progress=lambda m: print(m, file=sys.stderr, flush=True))
        report_fitted(out)
        print(json.dumps(_clean({"benchmark": "physio_fitted_arousal", "machine": machine_info(),
                                 "profiles": profiles, "train_games_per_profile": args.train_games,
                                 "train_seed_offset": TRAIN_SEED_OFFSET, "eval_games_per_profile": n} | out)))
        return 0
    say = lambda m: print(m, file=sys.stderr, flush=True)  # noqa: E731
    if args.tracking_eval:
        n_long = 2 if args.quick else args.long_games
        out = tracking_evaluation(profiles, n, n_long, progress=say)
        report_tracking(out)
        print(json.dumps(_clean({"benchmark": "physio_tracking_baseline", "machine": machine_info(),
                                 "profiles": profiles, "games_per_profile": n,
                                 "long_games_per_profile": n_long} | out)))
        return 0
    if args.baseline_sweep:
        out = baseline_sweep(profiles, n, 2 if args.quick else args.long_games, 2 if args.quick else args.sessions,
                             progress=say)
        report_sweep(out)
        print(json.dumps(_clean({"benchmark": "physio_baseline_sweep", "machine": machine_info(), "profiles": profiles,
                                 "games_per_profile": n, "rows": out})))
        return 0
    results = run(n, profiles, variants=VARIANTS + SWEEP_VARIANTS, progress=say, seed_offset=args.seed_offset)
    report(results)
    n_long = min(n, args.long_games)
    long_results = run(n_long, profiles, variants=long_variants(), progress=say,
                       seed_offset=args.seed_offset) if n_long > 0 else {}
    if long_results:
        report_long(long_results)
    n_sessions = min(n, args.sessions)
    sessions = run_sessions(profiles, n_sessions, BASELINE_MODES, args.seed_offset) if n_sessions > 0 else {}
    if sessions:
        report_sessions(sessions)
    d = results["default"]
    summary = {
        "benchmark": "physio",
        "machine": machine_info(),
        "profiles": profiles,
        "games_per_profile": n,
        "seed_offset": args.seed_offset,
        "primary": "default",
        "arousal_accuracy": d["arousal_accuracy"],
        "detection_delay_s_p50": d["detection_delay_s_p50"],
        "false_high_per_min": d["false_high_per_min"],
        "user_state_accuracy": d["user_state_accuracy"],
        "user_state_ci95": d["user_state_ci95"],
        "outcome_settle_s": SETTLE_S,
        "at_decision_accuracy": d["at_decision_accuracy"],
        "at_reaction_accuracy": d["at_reaction_accuracy"],
        "at_decision_accuracy_react_at_once": results["default_react_at_once"]["at_decision_accuracy"],
        "at_reaction_accuracy_react_at_once": results["default_react_at_once"]["at_reaction_accuracy"],
        "reaction_latency_s_p50": d["reaction_latency_s_p50"],
        "paper_user_state_accuracy": PAPER,
        "beats_paper": d["beats_paper"],
        "beats_paper_at_decisions": d["beats_paper_at_decisions"],
        "deliberation_arousal_model": DeliberationSettings().arousal.model,
        "deliberation_default": ("fitted" if DeliberationSettings().arousal.model == "fitted" else "default")
                                + ("_tracking" if PipelineConfig().baseline == "tracking" else ""),
        "fitted_user_state_accuracy": results["fitted"]["user_state_accuracy"],
        "fitted_user_state_ci95": results["fitted"]["user_state_ci95"],
        "fitted_at_decision_accuracy": results["fitted"]["at_decision_accuracy"],
        "fitted_at_decision_ci95": results["fitted"]["at_decision_ci95"],
        "fitted_beats_paper_at_decisions": results["fitted"]["beats_paper_at_decisions"],
        "pipeline_baseline": PipelineConfig().baseline,
        "variants": results,
        "long_games_per_profile": n_long,
        "long_games": long_results,
        "sessions_per_profile": n_sessions,
        "long_sessions": sessions,
    }
    print(json.dumps(_clean(summary)))
    return 0


if __name__ == "__main__":
    sys.exit(main())
