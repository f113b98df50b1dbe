"""Learning benchmark: MAXQ-Q against flat Q-learning on the memory game (the paper's Figure 5).

Run ``python -m benchmarks.learning`` (``--quick`` for a smoke run, ``--jobs N`` worker
processes, 2 by default; ``--sweep`` for the hyper-parameter sweep, ``--sweep-schedules`` for the
schedule options swept on top of it, ``--sweep-discount`` for the discount swept on top of those,
``--decide`` for the decision among their finalists that the presets come from; ``--throughput``
for training steps/s alone, to be run when the machine is quiet).

What it measures, over several learner seeds (``docs/task-graph.md`` "Convergence" defines
the terms):

1. A learning curve per learner and seed (:func:`services.deliberation.training.learning_curve`):
   greedy return on fixed evaluation games against training episodes, with each learner's
   preset hyper-parameters (``MAXQ_STAGE1``, ``FLAT_STAGE1``, chosen by the sweeps and
   ``--decide`` on other seeds and other games).
2. ``*_episodes_to_converge`` (median over seeds), ``speedup`` (flat over MAXQ),
   ``*_final_return`` (mean over seeds), ``*_table_entries`` (mean over seeds, at the end),
   ``steps_per_s`` (training throughput in these runs), and the episodes until each learner's
   smoothed curve reaches the rule policy's return on the same evaluation games.
3. Every trained learner and the backbone's rule policy on the same seeded test games (a
   third, disjoint set): mean return, undesired actions, interactions and help questions asked
   per game; MAXQ also in hierarchical-greedy execution.
4. MAXQ against flat Q on the test games, two ways (``final_return_comparison``): paired per
   test game (each game's return averaged over a learner's seeds, MAXQ minus flat, a 95 %
   interval over the games: how sure the difference is *for these trained agents*), and over
   seeds (Welch's 95 % interval on the per-seed test returns: it includes the training
   variance between seeds). An interval that contains 0 means "not significantly different",
   which is not the bar "at least as good".
5. MAXQ against flat Q on ``further_games`` further games (``further_seed_base + k``, another
   disjoint set, which no choice of a preset or variant has used; its first 300 games are one of
   the five sets in "Which games"), paired per game as on the test games. A
   game's return varies with an sd of about 48, so one set's mean difference moves by several
   points from set to set (``docs/task-graph.md``, "Which games"); the further games are the
   larger sample.
6. MAXQ as deployed (informational): each MAXQ agent after stage 1's ``REFRESH_EPISODES``
   refresh games, on the evaluation games and the test games, and paired against flat Q there;
   not played with no refresh games (the default), when the deployed agent is the curve's.

The sweep (``--sweep``; ``--learner maxq`` or ``flat`` re-runs one learner's half only, as when
only MAXQ's task graph changed: every run is deterministic from its seed, so the other half
would come out the same) runs one grid for both learners: constant alpha (``SWEEP_ALPHAS``) x
per-episode epsilon decay (``SWEEP_DECAYS``) x initial table value (``SWEEP_INITS``). A
configuration whose epsilon is still above ``MAX_FINAL_EPSILON`` at the end of the learner's
budget is skipped (it cannot have converged by construction; the same rule for both). Pass 1
runs every configuration on tuning seed 100; pass 2 runs each learner's best
``SWEEP_FINALISTS`` on seed 101; the choice, per learner, is the best mean final return over
both seeds, preferring among those within ``SWEEP_TOLERANCE`` of it the one that converges in
the fewest episodes. Tuning uses its own evaluation games (seeds from ``SWEEP_EVAL_BASE``).
With ``--score fresh`` (the default for the command line since session 9; any of the three
sweeps) "final return" in those rules is replaced by each run's final agent's mean return on
``SWEEP_FRESH_GAMES`` fresh games (``fresh_seeds``), the same for every run of both learners; the
curves are still drawn on the tuning games, and "converges" is still theirs. With ``--score
curve`` it is the curve's last 20 % on the tuning games, which every sweep before session 9 used.
The schedules and discount sweeps' bases (``SCHEDULE_BASES``, ``DISCOUNT_BASES``) are what the
fresh-scored sweeps before them chose (session 9's chain): another chain must re-derive them
from its own earlier stages.

The decision (``--decide``, also with ``--learner``) plays each learner's ``DECISION_CANDIDATES``
(the discount sweep's finalists and the learner's preset before that chain) on
``DECISION_SEEDS`` (ten learner seeds), every final agent on the fresh games, and chooses by the
same rule (:func:`choose_admissible`), with one condition for MAXQ, whose preset is the robot's
stage 1: stage 2 must personalise from it (:func:`personalises`, at most
``PERSONALISATION_MAX_GAMES``). The presets are its choices.

The schedules sweep (``--sweep-schedules``, also with ``--learner``) tunes the learners'
schedule options with the same two passes, seeds, games, budgets and choice: each learner's
``SCHEDULE_BASES`` (its pass-1 top ``SWEEP_FINALISTS`` of the grid above) x exploration floor
(``SCHEDULE_EPSILON_FLOORS``) x learning rate (``SCHEDULE_ALPHA_FLOORS``: constant, or annealed
towards a share of alpha by the factor :func:`alpha_decay_for` the learner's budget). The same
construction for both learners; the floor-0, constant-alpha configurations are the bases, so
their figures equal the full sweep's (every run is deterministic from its seed). The bases go
to pass 2 as well as the pass-1 best (``incumbents``): a schedule option must beat them over both
tuning seeds, not on seed 100 alone.

The discount sweep (``--sweep-discount``, also with ``--learner``) tunes the discount per second of
interaction (``LearnerSettings.gamma``, SMDP discounting by each interaction's duration) the same
way: each learner's ``DISCOUNT_BASES`` (its choice of the schedules sweep and its other finalists
there, all undiscounted) x ``DISCOUNT_GAMMAS``, with the same passes, seeds, games, budgets, epsilon rule
and choice, and the bases as incumbents. Every curve, here as everywhere, is the *undiscounted*
game return: the discount changes what the learners learn, not what they are measured by.

The last line printed is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import json
import math
import multiprocessing
import os
import statistics
import sys
import tempfile
import time
from collections.abc import Callable, Iterable, Sequence
from dataclasses import asdict, dataclass, fields, replace
from pathlib import Path
from typing import Any

from rich.console import Console
from rich.table import Table
from scipy import stats

from benchmarks._util import machine_info, start_watchdog
from services.deliberation.training import (
    CONVERGENCE_BAND,
    CONVERGENCE_TAIL,
    CONVERGENCE_WINDOW,
    FLAT_STAGE1,
    MAXQ_STAGE1,
    REFRESH_EPISODES,
    Algorithm,
    Curve,
    EvalProtocol,
    EvalResult,
    LearnerSettings,
    evaluate_agent,
    evaluate_rule_policy,
    learning_curve,
    make_agent,
    make_env,
    moving_average,
    refresh_root_values,
)

BENCHMARK = "learning"
SWEEP_ALPHAS = (0.0125, 0.025, 0.05, 0.1, 0.2, 0.4, 0.8)
SWEEP_DECAYS = (0.98, 0.99, 0.995, 0.998, 0.999, 0.9995, 0.99975)
SWEEP_INITS = (0.0, 1.0)
SWEEP_SEEDS = (100, 101)
SWEEP_EVAL_BASE = 2_000_000
SWEEP_TOLERANCE = 5.0
"""Return units: configurations this close to the best final return count as equally good."""
SWEEP_FINALISTS = 3
"""Configurations per learner re-run on the second tuning seed."""
MAX_FINAL_EPSILON = 0.05
SWEEP_SCORES = ("curve", "fresh")
"""What a sweep ranks configurations by (``--score``): ``curve``, the mean of the learning curve's
last 20 % on the ``SWEEP_EVAL_BASE`` tuning games (every sweep before session 9); ``fresh``, the final
agent's mean return on ``SWEEP_FRESH_GAMES`` games no curve has played (``docs/task-graph.md``,
session 8: the curve's 20 games, shared by every configuration, reward what suits them)."""
SWEEP_FRESH_GAMES = 300
SWEEP_FRESH_BASE = 2_500_000
"""Fresh game ``k`` is reset with seed ``SWEEP_FRESH_BASE + k``: disjoint from the evaluation
(``1_000_000 + k``), tuning (``2_000_000 + k``), test and earlier sessions' further (``3_000_000 + k``
to ``5_000_000 + k``), refresh (``6_000_000 + seed``) and the benchmark's further (``7_000_000 + k``)
games."""

# The schedules sweep (``--sweep-schedules``): each learner's best configurations of the grid
# above crossed with the schedule options. Its bases are each learner's pass-1 top
# ``SWEEP_FINALISTS`` of the full sweep scored ``fresh`` (session 9, docs/task-graph.md, "The
# fresh-scored chain"), as (alpha, epsilon decay, initial value); re-deriving them re-runs that sweep.
SCHEDULE_BASES: dict[str, tuple[tuple[float, float, float], ...]] = {
    "maxq": ((0.8, 0.98, 1.0), (0.4, 0.99, 1.0), (0.2, 0.995, 1.0)),
    "flat": ((0.0125, 0.99975, 1.0), (0.05, 0.99975, 0.0), (0.05, 0.99975, 1.0)),
}
SCHEDULE_EPSILON_FLOORS = (0.0, 0.02, 0.05)
"""Exploration floors (``LearnerSettings.epsilon_floor``)."""
SCHEDULE_ALPHA_FLOORS: tuple[float | None, ...] = (None, 0.25, 0.0)
"""Learning-rate options: None is a constant alpha; a number anneals alpha towards that share of
it, with the excess over the floor falling to ``MAX_FINAL_EPSILON`` of its start by the end of
the learner's budget (:func:`alpha_decay_for`): the same rule for both learners."""

# The discount sweep (``--sweep-discount``): each learner's choice of the schedules sweep and its
# other finalists there (session 9's fresh-scored chain, docs/task-graph.md; all undiscounted)
# crossed with the discount per second. Interactions last 3-25 s (about 7 s typically), so 0.98
# per second is about 0.87 per interaction.
DISCOUNT_BASES: dict[str, tuple[LearnerSettings, ...]] = {
    "maxq": (
        LearnerSettings(alpha=0.4, epsilon_decay=0.99, initial_value=1.0, alpha_decay=0.9985, alpha_floor=0.1),
        LearnerSettings(alpha=0.4, epsilon_decay=0.99, initial_value=1.0),
        LearnerSettings(alpha=0.8, epsilon_decay=0.98, initial_value=1.0, epsilon_floor=0.02, alpha_decay=0.9985),
        LearnerSettings(alpha=0.2, epsilon_decay=0.995, initial_value=1.0),
        LearnerSettings(alpha=0.8, epsilon_decay=0.98, initial_value=1.0),
    ),
    "flat": (
        LearnerSettings(alpha=0.05, epsilon_decay=0.99975, initial_value=0.0),
        LearnerSettings(alpha=0.0125, epsilon_decay=0.99975, initial_value=1.0, epsilon_floor=0.02),
        LearnerSettings(alpha=0.0125, epsilon_decay=0.99975, initial_value=1.0, epsilon_floor=0.05,
                        alpha_decay=0.99985, alpha_floor=0.003125),
        LearnerSettings(alpha=0.0125, epsilon_decay=0.99975, initial_value=1.0),
        LearnerSettings(alpha=0.05, epsilon_decay=0.99975, initial_value=0.0, epsilon_floor=0.02, alpha_decay=0.99985,
                        alpha_floor=0.0125),
        LearnerSettings(alpha=0.05, epsilon_decay=0.99975, initial_value=1.0),
    ),
}
DISCOUNT_GAMMAS = (1.0, 0.995, 0.99, 0.98, 0.95, 0.9, 0.8, 0.7, 0.6)
"""Discounts per second of interaction (``LearnerSettings.gamma``); 1 is the undiscounted game."""

# The decision (``--decide``): each learner's candidates on more learner seeds, every final agent
# on the fresh games. The candidates are the discount sweep's finalists (session 9, scored
# ``fresh``) and, last, the learner's preset before that chain (the incumbent: it must be beaten
# on the same seeds and games, not only on the two the sweeps had).
DECISION_SEEDS = tuple(range(100, 110))
"""Learner seeds of the decision: the two tuning seeds and eight more (two seeds could not tell
configurations within about 7 apart: one configuration's two seeds differed by up to 9)."""
DECISION_CANDIDATES: dict[str, tuple[LearnerSettings, ...]] = {
    # MAXQ's discount finalists were its five bases, undiscounted; flat Q's, its six and one at 0.98
    "maxq": (*DISCOUNT_BASES["maxq"],
             LearnerSettings(alpha=0.1, epsilon_decay=0.995, initial_value=1.0, epsilon_floor=0.05,
                             alpha_decay=0.9985, alpha_floor=0.0, gamma=0.9)),
    "flat": (*DISCOUNT_BASES["flat"], replace(DISCOUNT_BASES["flat"][2], gamma=0.98),
             LearnerSettings(alpha=0.025, epsilon_decay=0.99975, initial_value=0.0, epsilon_floor=0.02, gamma=0.99)),
}
PERSONALISATION_SEEDS = tuple(range(1, 11))
"""Simulated people per profile of the decision's stage-2 check (the deliberation benchmark's first block)."""
PERSONALISATION_MAX_GAMES = 5.0
"""A MAXQ preset is the robot's stage 1, and stage 2 starts from it: the decision admits a MAXQ
configuration only if, trained as the robot's (seed 0), ``personalisation_games`` is at most
this (the largest over the kinds of person of the median games to settle; none when a kind's
median person does not settle): issue 4's "within a handful of games"."""


@dataclass(frozen=True)
class Plan:
    """What one benchmark run does.

    Parameters:
        seeds: Learner seeds of the reported runs.
        maxq_episodes: MAXQ-Q training episodes per seed.
        flat_episodes: Flat Q-learning training episodes per seed.
        maxq_every: Episodes between MAXQ evaluations.
        flat_every: Episodes between flat-Q evaluations (same number of points as MAXQ).
        eval_games: Games per evaluation point.
        eval_seed_base: First evaluation game's seed.
        test_games: Games of the policy comparison (trained learners against the rule policy).
        test_seed_base: First test game's seed.
        further_games: Further games every trained learner plays (the larger paired comparison).
        further_seed_base: First further game's seed.
        jobs: Worker processes.
        budget_s: Watchdog: the run is aborted after this many seconds.
    """

    seeds: tuple[int, ...] = (0, 1, 2, 3, 4)
    maxq_episodes: int = 2000
    flat_episodes: int = 20000
    maxq_every: int = 50
    flat_every: int = 500
    eval_games: int = 30
    eval_seed_base: int = 1_000_000
    test_games: int = 200
    test_seed_base: int = 3_000_000
    further_games: int = 900
    further_seed_base: int = 7_000_000
    jobs: int = min(2, os.cpu_count() or 1)
    budget_s: float = 3600.0

    @classmethod
    def quick(cls) -> Plan:
        """A smoke run: two seeds, short budgets, few games."""
        return cls(seeds=(0, 1), maxq_episodes=200, flat_episodes=2000, maxq_every=10, flat_every=100,
                   eval_games=10, test_games=30, further_games=30, budget_s=900.0)

    def for_sweep(self) -> Plan:
        """The sweep's evaluation: the same points, 20 games (cheaper), other games."""
        return replace(self, eval_games=20, eval_seed_base=SWEEP_EVAL_BASE)

    def episodes(self, algorithm: Algorithm) -> int:
        """Training episodes of ``algorithm``."""
        return self.maxq_episodes if algorithm == "maxq" else self.flat_episodes

    def protocol(self, algorithm: Algorithm, seed_base: int | None = None) -> EvalProtocol:
        """Evaluation protocol of ``algorithm``."""
        every = self.maxq_every if algorithm == "maxq" else self.flat_every
        return EvalProtocol(every=every, games=self.eval_games,
                            seed_base=self.eval_seed_base if seed_base is None else seed_base)


@dataclass(frozen=True)
class RunSpec:
    """One training run (picklable, for worker processes)."""

    algorithm: Algorithm
    settings: LearnerSettings
    seed: int
    episodes: int
    protocol: EvalProtocol
    test_seeds: tuple[int, ...] = ()
    fresh_seeds: tuple[int, ...] = ()
    further_seeds: tuple[int, ...] = ()


@dataclass
class RunResult:
    """A run's curve and, when asked for, its final learner on the test games."""

    spec: RunSpec
    curve: Curve
    test: EvalResult | None
    seconds: float
    test_hierarchical_greedy: EvalResult | None = None
    refreshed_eval: EvalResult | None = None
    refreshed_test: EvalResult | None = None
    fresh: EvalResult | None = None
    further: EvalResult | None = None


def run_one(spec: RunSpec) -> RunResult:
    """Trains one learner (a worker-process entry point).

    A MAXQ run with test games is also measured as deployed: after stage 1's
    :func:`refresh_root_values` games (what ``brian train`` and the deliberation service add),
    on the evaluation games (one point) and the test games. Informational: the bar's figures are
    the curve's. With no refresh games (the default) the deployed agent is the curve's, so
    nothing more is played.
    """
    start = time.perf_counter()
    curve, agent = learning_curve(spec.algorithm, spec.settings, spec.seed, spec.episodes, spec.protocol)
    fresh = evaluate_agent(agent, make_env(), spec.fresh_seeds) if spec.fresh_seeds else None
    test = evaluate_agent(agent, make_env(), spec.test_seeds) if spec.test_seeds else None
    further = evaluate_agent(agent, make_env(), spec.further_seeds) if spec.further_seeds else None
    greedy = refreshed_eval = refreshed_test = None
    if spec.test_seeds and spec.algorithm == "maxq":
        greedy = evaluate_agent(agent, make_env(), spec.test_seeds, mode="hierarchical_greedy")
        if REFRESH_EPISODES:
            refresh_root_values(agent, spec.seed)  # in place: the other figures are taken already
            refreshed_eval = evaluate_agent(agent, make_env(), spec.protocol.seeds())
            refreshed_test = evaluate_agent(agent, make_env(), spec.test_seeds)
    return RunResult(spec, curve, test, time.perf_counter() - start, greedy, refreshed_eval, refreshed_test, fresh,
                     further)


def run_all(specs: Sequence[RunSpec], pool: Any, log: Any) -> list[RunResult]:
    """Runs every spec, in ``pool`` (a ``multiprocessing`` pool) or here when None, in order."""
    results: dict[int, RunResult] = {}
    started = time.perf_counter()

    def done(i: int, r: RunResult) -> None:
        results[i] = r
        c = r.curve
        log(f"{len(results)}/{len(specs)} {c.algorithm} seed {c.seed} {c.settings.label()}: final "
            f"{c.final_return():.1f}, converged at {c.converged_at()}, {r.seconds:.0f} s "
            f"(elapsed {time.perf_counter() - started:.0f} s)")

    if pool is None:
        for i, spec in enumerate(specs):
            done(i, run_one(spec))
    else:
        for i, r in pool.imap_unordered(_indexed, list(enumerate(specs))):
            done(i, r)
    return [results[i] for i in range(len(specs))]


def _indexed(item: tuple[int, RunSpec]) -> tuple[int, RunResult]:
    return item[0], run_one(item[1])


# -- figures ------------------------------------------------------------------------------------


def episodes_to_reach(curve: Curve, level: float) -> int | None:
    """First evaluation point whose moving average reaches ``level`` (None if never)."""
    for ep, value in zip(curve.episodes, moving_average(curve.returns)):
        if value >= level:
            return ep
    return None


def plateaued(curve: Curve) -> bool:
    """Whether the run was long enough: the tail's mean is within half the band of the mean of
    the same number of points just before it (the curve no longer climbs or falls)."""
    n = max(1, round(len(curve.returns) * CONVERGENCE_TAIL))
    if len(curve.returns) < 2 * n:
        return False
    before = statistics.fmean(curve.returns[-2 * n:-n])
    return abs(curve.final_return() - before) <= CONVERGENCE_BAND / 2


def _median_or_none(values: Iterable[int | None]) -> float | None:
    values = list(values)
    if not values or any(v is None for v in values):
        return None
    return float(statistics.median(values))


def algorithm_figures(results: Sequence[RunResult], rule_eval_return: float) -> dict[str, Any]:
    """Figures of one algorithm's runs."""
    curves = [r.curve for r in results]
    conv = [c.converged_at() for c in curves]
    reach = [episodes_to_reach(c, rule_eval_return) for c in curves]
    tests = [r.test for r in results if r.test is not None]
    out: dict[str, Any] = {
        "settings": asdict(curves[0].settings),
        "episodes_to_converge": _median_or_none(conv),
        "episodes_to_converge_per_seed": conv,
        "episodes_to_rule_level": _median_or_none(reach),
        "episodes_to_rule_level_per_seed": reach,
        "final_return": round(statistics.fmean(c.final_return() for c in curves), 2),
        "final_return_per_seed": [round(c.final_return(), 2) for c in curves],
        "final_return_sd": round(statistics.pstdev(c.final_return() for c in curves), 2),
        "plateaued_per_seed": [plateaued(c) for c in curves],
        "table_entries": round(statistics.fmean(c.entries[-1] for c in curves)),
        "table_entries_per_seed": [c.entries[-1] for c in curves],
        "steps_per_s": round(statistics.fmean(c.steps_per_s for c in curves)),
        "train_steps": sum(c.train_steps for c in curves),
        "run_seconds": round(sum(r.seconds for r in results), 1),
    }
    if tests:
        out["test_return"] = round(statistics.fmean(t.mean_return for t in tests), 2)
        out["test_return_per_seed"] = [round(t.mean_return, 2) for t in tests]
        out["test_undesired"] = round(statistics.fmean(t.undesired for t in tests), 3)
        out["test_steps"] = round(statistics.fmean(t.steps for t in tests), 1)
        out["test_questions"] = round(statistics.fmean(t.questions for t in tests), 2)
    further = [r.further for r in results if r.further is not None]
    if further:
        out["further_return"] = round(statistics.fmean(t.mean_return for t in further), 2)
        out["further_return_per_seed"] = [round(t.mean_return, 2) for t in further]
    greedy = [r.test_hierarchical_greedy for r in results if r.test_hierarchical_greedy is not None]
    if greedy:
        out["test_return_hierarchical_greedy"] = round(statistics.fmean(t.mean_return for t in greedy), 2)
        out["test_return_hierarchical_greedy_per_seed"] = [round(t.mean_return, 2) for t in greedy]
    deployed = [r for r in results if r.refreshed_eval is not None and r.refreshed_test is not None]
    if deployed:
        out["deployed"] = {  # after the refresh games (see run_one)
            "eval_return": round(statistics.fmean(r.refreshed_eval.mean_return for r in deployed), 2),
            "eval_return_per_seed": [round(r.refreshed_eval.mean_return, 2) for r in deployed],
            "eval_return_before": round(statistics.fmean(r.curve.returns[-1] for r in deployed), 2),
            "test_return": round(statistics.fmean(r.refreshed_test.mean_return for r in deployed), 2),
            "test_return_per_seed": [round(r.refreshed_test.mean_return, 2) for r in deployed],
            "test_undesired": round(statistics.fmean(r.refreshed_test.undesired for r in deployed), 3),
        }
    return out


def compare_on_test_games(maxq: Sequence[EvalResult], flat: Sequence[EvalResult]) -> dict[str, Any]:
    """MAXQ minus flat Q on the same test games: paired per game, and over learner seeds.

    Args:
        maxq: Each MAXQ seed's play of the test games (the same games, in the same order).
        flat: Each flat-Q seed's play of them.
    """
    games = len(maxq[0].returns)
    if any(len(t.returns) != games for t in (*maxq, *flat)):
        raise ValueError("every agent must have played the same test games")
    per_game = [statistics.fmean(t.returns[k] for t in maxq) - statistics.fmean(t.returns[k] for t in flat)
                for k in range(games)]
    mean = statistics.fmean(per_game)
    half = stats.t.ppf(0.975, games - 1) * statistics.stdev(per_game) / math.sqrt(games)
    m, f = [t.mean_return for t in maxq], [t.mean_return for t in flat]
    out: dict[str, Any] = {
        "paired_per_game": {"games": games, "mean_difference": round(mean, 2),
                            "ci95": [round(mean - half, 2), round(mean + half, 2)],
                            "maxq_better_games": sum(d > 0 for d in per_game),
                            "flat_better_games": sum(d < 0 for d in per_game)},
    }
    if len(m) > 1 and len(f) > 1:
        vm, vf = statistics.variance(m) / len(m), statistics.variance(f) / len(f)
        diff = statistics.fmean(m) - statistics.fmean(f)
        dof = (vm + vf) ** 2 / (vm**2 / (len(m) - 1) + vf**2 / (len(f) - 1)) if vm + vf > 0 else 1.0
        half_seeds = stats.t.ppf(0.975, dof) * math.sqrt(vm + vf)
        out["over_seeds"] = {"seeds": [len(m), len(f)], "mean_difference": round(diff, 2),
                             "ci95": [round(diff - half_seeds, 2), round(diff + half_seeds, 2)],
                             "welch_dof": round(dof, 1)}
    return out


def figures(plan: Plan, results: Sequence[RunResult], rule_eval: EvalResult, rule_test: EvalResult,
            info: dict[str, Any], seconds: float) -> dict[str, Any]:
    """The benchmark's JSON object."""
    per = {a: algorithm_figures([r for r in results if r.spec.algorithm == a], rule_eval.mean_return)
           for a in ("maxq", "flat")}
    m, f = per["maxq"], per["flat"]
    maxq_tests = [r.test for r in results if r.spec.algorithm == "maxq" and r.test is not None]
    flat_tests = [r.test for r in results if r.spec.algorithm == "flat" and r.test is not None]
    comparison = compare_on_test_games(maxq_tests, flat_tests) if maxq_tests and flat_tests else None
    deployed_tests = [r.refreshed_test for r in results if r.refreshed_test is not None]
    if comparison and deployed_tests:
        comparison["deployed_paired_per_game"] = compare_on_test_games(deployed_tests, flat_tests)["paired_per_game"]
    maxq_further = [r.further for r in results if r.spec.algorithm == "maxq" and r.further is not None]
    flat_further = [r.further for r in results if r.spec.algorithm == "flat" and r.further is not None]
    if comparison and maxq_further and flat_further:
        comparison["further_paired_per_game"] = compare_on_test_games(maxq_further, flat_further)["paired_per_game"]
    speedup = (f["episodes_to_converge"] / m["episodes_to_converge"]
               if m["episodes_to_converge"] and f["episodes_to_converge"] else None)
    fig: dict[str, Any] = {
        "benchmark": BENCHMARK,
        "maxq_episodes_to_converge": m["episodes_to_converge"],
        "flat_episodes_to_converge": f["episodes_to_converge"],
        "speedup": round(speedup, 2) if speedup else None,
        "maxq_final_return": m["final_return"],
        "flat_final_return": f["final_return"],
        "maxq_table_entries": m["table_entries"],
        "flat_table_entries": f["table_entries"],
        "maxq_steps_per_s": m["steps_per_s"],
        "flat_steps_per_s": f["steps_per_s"],
        "steps_per_s": {"maxq": m["steps_per_s"], "flat": f["steps_per_s"]},
        "maxq_episodes_to_rule_level": m["episodes_to_rule_level"],
        "flat_episodes_to_rule_level": f["episodes_to_rule_level"],
        "policy_vs_rule": {
            "games": plan.test_games,
            "test_seed_base": plan.test_seed_base,
            "maxq_return": m.get("test_return"),
            "maxq_undesired_per_game": m.get("test_undesired"),
            "flat_return": f.get("test_return"),
            "flat_undesired_per_game": f.get("test_undesired"),
            "rule_return": round(rule_test.mean_return, 2),
            "rule_undesired_per_game": round(rule_test.undesired, 3),
            "rule_steps": round(rule_test.steps, 1),
            "maxq_steps": m.get("test_steps"),
            "flat_steps": f.get("test_steps"),
            "maxq_questions_per_game": m.get("test_questions"),
            "flat_questions_per_game": f.get("test_questions"),
            "rule_questions_per_game": round(rule_test.questions, 2),
            "maxq_hierarchical_greedy_return": m.get("test_return_hierarchical_greedy"),
            "further_games": plan.further_games,
            "further_seed_base": plan.further_seed_base,
            "maxq_further_return": m.get("further_return"),
            "flat_further_return": f.get("further_return"),
        },
        "rule_eval_return": round(rule_eval.mean_return, 2),
        "final_return_comparison": comparison,
        "bar": {
            "speedup_at_least_3": bool(speedup and speedup >= 3),
            "final_return_at_least_flat": m["final_return"] >= f["final_return"],
            "fewer_table_entries": m["table_entries"] < f["table_entries"],
        },
        "convergence": {"band": CONVERGENCE_BAND, "window_points": CONVERGENCE_WINDOW, "tail_share": CONVERGENCE_TAIL},
        "maxq": m,
        "flat": f,
        "plan": asdict(plan),
        "machine": info,
        "loadavg_1m_end": round(os.getloadavg()[0], 2),
        "total_s": round(seconds, 1),
    }
    return fig


def render(fig: dict[str, Any], console: Console) -> None:
    """The readable table."""
    m = fig["machine"]
    console.print(f"[bold]learning benchmark[/bold]  {m['date']}  {m['cpu_count']} CPU ({m['cpu_model']}), "
                  f"load {m['loadavg_1m_start']} -> {fig['loadavg_1m_end']}, {fig['plan']['jobs']} job(s)")
    t = Table("figure", "MAXQ-Q", "flat Q", title="MAXQ-Q against flat Q-learning (memory game, stage 1)")
    mq, fq = fig["maxq"], fig["flat"]
    t.add_row("hyper-parameters", _settings(mq["settings"]), _settings(fq["settings"]))
    t.add_row("training episodes per seed", str(fig["plan"]["maxq_episodes"]), str(fig["plan"]["flat_episodes"]))
    t.add_row("episodes to converge (median)", _fmt(mq["episodes_to_converge"]), _fmt(fq["episodes_to_converge"]))
    t.add_row("  per seed", _list(mq["episodes_to_converge_per_seed"]), _list(fq["episodes_to_converge_per_seed"]))
    t.add_row("episodes to the rule policy's return", _fmt(mq["episodes_to_rule_level"]),
              _fmt(fq["episodes_to_rule_level"]))
    t.add_row("final return (mean ± sd over seeds)", f"{mq['final_return']:.1f} ± {mq['final_return_sd']:.1f}",
              f"{fq['final_return']:.1f} ± {fq['final_return_sd']:.1f}")
    t.add_row("plateaued (per seed)", _list(["yes" if x else "no" for x in mq["plateaued_per_seed"]]),
              _list(["yes" if x else "no" for x in fq["plateaued_per_seed"]]))
    t.add_row("table entries", str(mq["table_entries"]), str(fq["table_entries"]))
    t.add_row("training steps/s", str(mq["steps_per_s"]), str(fq["steps_per_s"]))
    console.print(t)
    console.print(f"speedup (flat / MAXQ episodes to converge): {_fmt(fig['speedup'])}; bar: {fig['bar']}")
    p = fig["policy_vs_rule"]
    t2 = Table("policy", "return per game", "undesired actions per game", "interactions", "questions asked",
               title=f"on the same {p['games']} seeded test games")
    t2.add_row("MAXQ-Q (trained, each seed)", _fmt(p["maxq_return"]), _fmt(p["maxq_undesired_per_game"]),
               _fmt(p["maxq_steps"]), _fmt(p["maxq_questions_per_game"]))
    t2.add_row("flat Q (trained, each seed)", _fmt(p["flat_return"]), _fmt(p["flat_undesired_per_game"]),
               _fmt(p["flat_steps"]), _fmt(p["flat_questions_per_game"]))
    t2.add_row("rule policy", _fmt(p["rule_return"]), _fmt(p["rule_undesired_per_game"]), _fmt(p["rule_steps"]),
               _fmt(p["rule_questions_per_game"]))
    console.print(t2)
    console.print("MAXQ in hierarchical-greedy execution on the test games: "
                  f"{_fmt(p['maxq_hierarchical_greedy_return'])}")
    d = mq.get("deployed")
    if d:
        console.print(f"MAXQ as deployed (after stage 1's refresh games; informational): evaluation games "
                      f"{d['eval_return']:.1f} (last curve point before: {d['eval_return_before']:.1f}), "
                      f"test games {d['test_return']:.1f}, {d['test_undesired']:.2f} undesired per game")
    c = fig["final_return_comparison"]
    if c:
        g = c["paired_per_game"]
        console.print(f"MAXQ - flat Q, paired over the {g['games']} test games: {_paired(g)}")
        if "further_paired_per_game" in c:
            g = c["further_paired_per_game"]
            console.print(f"MAXQ - flat Q, paired over the {g['games']} further games (returns "
                          f"{_fmt(p['maxq_further_return'])} and {_fmt(p['flat_further_return'])}): {_paired(g)}")
        if "deployed_paired_per_game" in c:
            g = c["deployed_paired_per_game"]
            console.print(f"MAXQ as deployed - flat Q, paired over the test games: {g['mean_difference']:+.2f}, 95 % CI "
                          f"[{g['ci95'][0]:+.2f}, {g['ci95'][1]:+.2f}]")
        if "over_seeds" in c:
            o = c["over_seeds"]
            console.print(f"MAXQ - flat Q over seeds (Welch): {o['mean_difference']:+.2f}, 95 % CI "
                          f"[{o['ci95'][0]:+.2f}, {o['ci95'][1]:+.2f}]")
    console.print(f"total {fig['total_s']} s")


def _paired(g: dict[str, Any]) -> str:
    """A paired comparison (:func:`compare_on_test_games`'s ``paired_per_game``) as text."""
    return (f"{g['mean_difference']:+.2f}, 95 % CI [{g['ci95'][0]:+.2f}, {g['ci95'][1]:+.2f}] "
            f"(MAXQ ahead on {g['maxq_better_games']} games, flat Q on {g['flat_better_games']})")


def _alpha_schedule(s: dict[str, Any]) -> str:
    if s["alpha_decay"] == 1.0:
        return "constant"
    return f"to {s['alpha_floor']:g} by {s['alpha_decay']:g}"


def _settings(s: dict[str, Any]) -> str:
    text = f"alpha {s['alpha']:g}, decay {s['epsilon_decay']:g}, init {s['initial_value']:g}"
    if s["epsilon_floor"]:
        text += f", epsilon floor {s['epsilon_floor']:g}"
    if s["alpha_decay"] != 1.0:
        text += f", alpha {_alpha_schedule(s)}"
    if s["gamma"] != 1.0:
        text += f", gamma {s['gamma']:g}/s"
    return text


def _fmt(x: Any) -> str:
    if x is None:
        return "not converged"
    return f"{x:.2f}" if isinstance(x, float) and not x.is_integer() else f"{x:g}" if isinstance(x, float) else str(x)


def _list(xs: Sequence[Any]) -> str:
    return ", ".join("-" if x is None else str(x) for x in xs)


# -- the benchmark ------------------------------------------------------------------------------


def benchmark(plan: Plan, pool: Any, log: Any) -> tuple[list[RunResult], EvalResult, EvalResult]:
    """The reported runs, and the rule policy on the evaluation and the test games."""
    test_seeds = tuple(plan.test_seed_base + k for k in range(plan.test_games))
    further_seeds = tuple(plan.further_seed_base + k for k in range(plan.further_games))
    settings = {"maxq": MAXQ_STAGE1, "flat": FLAT_STAGE1}
    specs = [RunSpec(a, settings[a], seed, plan.episodes(a), plan.protocol(a), test_seeds, further_seeds=further_seeds)
             for a in ("maxq", "flat") for seed in plan.seeds]
    results = run_all(specs, pool, log)
    env = make_env()
    rule_eval = evaluate_rule_policy(env, plan.protocol("maxq").seeds())
    rule_test = evaluate_rule_policy(env, test_seeds)
    return results, rule_eval, rule_test


# -- the sweep ----------------------------------------------------------------------------------


def sweep_grid(plan: Plan, learners: Sequence[Algorithm] = ("maxq", "flat"),
               ) -> tuple[list[tuple[Algorithm, LearnerSettings]], list[dict[str, Any]]]:
    """The swept configurations of ``learners``, and those skipped by the epsilon rule."""
    grid, skipped = [], []
    for algorithm in learners:
        episodes = plan.episodes(algorithm)
        for alpha in SWEEP_ALPHAS:
            for decay in SWEEP_DECAYS:
                for init in SWEEP_INITS:
                    _admit(algorithm, LearnerSettings(alpha=alpha, epsilon_decay=decay, initial_value=init),
                           episodes, grid, skipped)
    return grid, skipped


def _admit(algorithm: Algorithm, s: LearnerSettings, episodes: int,
           grid: list[tuple[Algorithm, LearnerSettings]], skipped: list[dict[str, Any]]) -> None:
    """The epsilon rule, the same for both learners and both sweeps: a configuration whose
    epsilon's decaying part is still above ``MAX_FINAL_EPSILON`` at the end of the budget is
    skipped (and listed); the others join the grid."""
    if s.epsilon_decay**episodes > MAX_FINAL_EPSILON:
        skipped.append({"algorithm": algorithm, **asdict(s), "final_epsilon": round(s.epsilon_decay**episodes, 3)})
    else:
        grid.append((algorithm, s))


def alpha_decay_for(episodes: int) -> float:
    """The per-episode factor that leaves ``MAX_FINAL_EPSILON`` of alpha's excess over its floor
    at the end of a budget of ``episodes`` (rounded to 5 decimals: 0.9985 for 2,000 episodes,
    0.99985 for 20,000)."""
    return round(MAX_FINAL_EPSILON ** (1.0 / episodes), 5)


def schedule_grid(plan: Plan, learners: Sequence[Algorithm] = ("maxq", "flat"),
                  ) -> tuple[list[tuple[Algorithm, LearnerSettings]], list[dict[str, Any]]]:
    """The schedules sweep's configurations: each learner's ``SCHEDULE_BASES`` x exploration
    floor x learning-rate option (the floor-0, constant-alpha ones are the bases themselves).

    The epsilon rule applies to the decaying part of epsilon (``decay**episodes`` at most
    ``MAX_FINAL_EPSILON``); a floor is an explicit choice on top of it.
    """
    grid, skipped = [], []
    for algorithm in learners:
        episodes = plan.episodes(algorithm)
        for alpha, decay, init in SCHEDULE_BASES[algorithm]:
            for floor in SCHEDULE_EPSILON_FLOORS:
                for share in SCHEDULE_ALPHA_FLOORS:
                    options: dict[str, float] = {"epsilon_floor": floor}
                    if share is not None:
                        options |= {"alpha_decay": alpha_decay_for(episodes), "alpha_floor": alpha * share}
                    _admit(algorithm, LearnerSettings(alpha=alpha, epsilon_decay=decay, initial_value=init, **options),
                           episodes, grid, skipped)
    return grid, skipped


def discount_bases(algorithm: Algorithm) -> list[LearnerSettings]:
    """``algorithm``'s ``DISCOUNT_BASES`` (undiscounted): the discount sweep's incumbents."""
    return list(DISCOUNT_BASES[algorithm])


def discount_grid(plan: Plan, learners: Sequence[Algorithm] = ("maxq", "flat"),
                  ) -> tuple[list[tuple[Algorithm, LearnerSettings]], list[dict[str, Any]]]:
    """The discount sweep's configurations: each learner's ``DISCOUNT_BASES`` x ``DISCOUNT_GAMMAS``
    (the gamma-1 ones are the bases themselves), admitted by the same epsilon rule."""
    grid, skipped = [], []
    for algorithm in learners:
        for base in discount_bases(algorithm):
            for gamma in DISCOUNT_GAMMAS:
                _admit(algorithm, replace(base, gamma=gamma), plan.episodes(algorithm), grid, skipped)
    return grid, skipped


def _score_key(score: str) -> str:
    """The row field a sweep scored by ``score`` ranks by."""
    if score not in SWEEP_SCORES:
        raise ValueError(f"unknown sweep score {score!r}: one of {', '.join(SWEEP_SCORES)}")
    return "final_return" if score == "curve" else "fresh_return"


def summarise_configs(results: Sequence[RunResult], algorithm: Algorithm, score: str = "curve",
                      ) -> list[dict[str, Any]]:
    """One row per configuration of ``algorithm``, best ``score`` first: mean final return over
    its seeds, the final agents' mean return on the fresh games (None when they played none) and
    more."""
    key = _score_key(score)
    rows: dict[LearnerSettings, list[RunResult]] = {}
    for r in results:
        if r.spec.algorithm == algorithm:
            rows.setdefault(r.spec.settings, []).append(r)
    table = []
    for s, runs in rows.items():
        curves = [r.curve for r in runs]
        conv = [c.converged_at() for c in curves]
        fresh = [r.fresh.mean_return for r in runs if r.fresh is not None]
        table.append({**asdict(s), "seeds": [c.seed for c in curves],
                      "final_return": round(statistics.fmean(c.final_return() for c in curves), 2),
                      "fresh_return": round(statistics.fmean(fresh), 2) if len(fresh) == len(runs) else None,
                      "per_seed_fresh": [round(f, 2) for f in fresh],
                      "episodes_to_converge": _median_or_none(conv), "per_seed_converge": conv,
                      "table_entries": round(statistics.fmean(c.entries[-1] for c in curves))})
    return sorted(table, key=lambda row: -(row[key] if row[key] is not None else -math.inf))


def settings_of(row: dict[str, Any]) -> LearnerSettings:
    """The settings a :func:`summarise_configs` row describes."""
    return LearnerSettings(**{f.name: row[f.name] for f in fields(LearnerSettings)})


def choose(rows: Sequence[dict[str, Any]], score: str = "curve") -> dict[str, Any]:
    """The best ``score`` (the final return, or the fresh games' return); among rows within
    ``SWEEP_TOLERANCE`` of it, the fastest to converge."""
    return choose_admissible(rows, score, lambda _row: True)


def choose_admissible(rows: Sequence[dict[str, Any]], score: str,
                      admissible: Callable[[dict[str, Any]], bool]) -> dict[str, Any]:
    """:func:`choose`'s rule among the rows ``admissible`` accepts: the best admissible ``score``;
    among the admissible rows within ``SWEEP_TOLERANCE`` of it, the fastest to converge.
    ``admissible`` is asked lazily, best score first and then fastest first, as it may be costly.

    Raises:
        ValueError: If a row has no such score, or no row is admissible.
    """
    key = _score_key(score)
    missing = [row for row in rows if row[key] is None]
    if missing:
        raise ValueError(f"cannot choose by the {score} score: {len(missing)} of {len(rows)} configurations "
                         "have none (a fresh score needs every run to have played the fresh games)")
    by_score = sorted(rows, key=lambda row: -row[key])
    best = next((row for row in by_score if admissible(row)), None)
    if best is None:
        raise ValueError(f"none of {len(rows)} configurations is admissible")
    near = sorted((row for row in by_score if row[key] >= best[key] - SWEEP_TOLERANCE),
                  key=lambda row: (row["episodes_to_converge"] is None, row["episodes_to_converge"] or 0, -row[key]))
    return next(row for row in near if admissible(row))


def schedule_bases(algorithm: Algorithm) -> list[LearnerSettings]:
    """``algorithm``'s ``SCHEDULE_BASES`` as settings (constant alpha, no exploration floor)."""
    return [LearnerSettings(alpha=a, epsilon_decay=d, initial_value=i) for a, d, i in SCHEDULE_BASES[algorithm]]


def fresh_seeds() -> tuple[int, ...]:
    """The fresh games of a ``fresh``-scored sweep, the same for every run of both learners."""
    return tuple(SWEEP_FRESH_BASE + k for k in range(SWEEP_FRESH_GAMES))


def sweep(plan: Plan, pool: Any, log: Any, learners: Sequence[Algorithm] = ("maxq", "flat"),
          grid_of: Any = sweep_grid, incumbents: Callable[[Algorithm], Sequence[LearnerSettings]] | None = None,
          score: str = "curve") -> dict[str, Any]:
    """Both passes of the sweep: every configuration on the first tuning seed, then the best
    ``SWEEP_FINALISTS`` of each learner on the second one, and the choice among those.

    Args:
        grid_of: The configurations, as :func:`sweep_grid` (the default) or :func:`schedule_grid`.
        incumbents: Configurations of each learner that go to pass 2 whatever their pass-1 rank
            (the schedules sweep's bases: the full sweep's finalists, which have two tuning
            seeds' results there, so that a new option must beat them on both seeds, not on one).
        score: What configurations are ranked by (``SWEEP_SCORES``); with ``fresh`` every run's
            final agent also plays :func:`fresh_seeds`.
    """
    _score_key(score)
    played = fresh_seeds() if score == "fresh" else ()
    sweep_plan = plan.for_sweep()
    grid, skipped = grid_of(plan, learners)
    log(f"sweep pass 1: {len(grid)} configurations on seed {SWEEP_SEEDS[0]}; {len(skipped)} skipped")
    first = run_all([RunSpec(a, s, SWEEP_SEEDS[0], plan.episodes(a), sweep_plan.protocol(a), fresh_seeds=played)
                     for a, s in grid], pool, log)
    finalists: list[tuple[Algorithm, LearnerSettings]] = []
    for algorithm in learners:
        chosen = [settings_of(row) for row in summarise_configs(first, algorithm, score)[:SWEEP_FINALISTS]]
        if incumbents is not None:
            chosen += [s for s in incumbents(algorithm) if s not in chosen]
        finalists += [(algorithm, s) for s in chosen]
    log(f"sweep pass 2: {len(finalists)} finalists on seeds {SWEEP_SEEDS[1:]}")
    second = run_all([RunSpec(a, s, seed, plan.episodes(a), sweep_plan.protocol(a), fresh_seeds=played)
                      for a, s in finalists for seed in SWEEP_SEEDS[1:]], pool, log)
    out: dict[str, Any] = {"score": score, "skipped": skipped}
    for algorithm in learners:
        keep = {s for a, s in finalists if a == algorithm}
        finals = summarise_configs([r for r in first if r.spec.settings in keep] + list(second), algorithm, score)
        out[algorithm] = {"pass1": summarise_configs(first, algorithm, score), "finalists": finals,
                          "chosen": choose(finals, score)}
    return out


def decide(plan: Plan, pool: Any, log: Any, learners: Sequence[Algorithm] = ("maxq", "flat"),
           candidates: dict[str, Sequence[LearnerSettings]] | None = None,
           admissible: Callable[[Algorithm, LearnerSettings], dict[str, Any]] | None = None) -> dict[str, Any]:
    """The decision: every candidate (``DECISION_CANDIDATES`` by default) on ``DECISION_SEEDS``,
    each final agent on :func:`fresh_seeds`, chosen by :func:`choose_admissible` on the fresh
    score.

    Args:
        admissible: Checks a candidate of a learner and returns a record with ``ok`` (the
            decision's MAXQ check is :func:`personalises`); None admits every candidate. Asked
            only for the candidates the rule reaches; every record is kept in the result.
    """
    candidates = DECISION_CANDIDATES if candidates is None else candidates
    fresh = fresh_seeds()
    sweep_plan = plan.for_sweep()
    specs = [RunSpec(a, s, seed, plan.episodes(a), sweep_plan.protocol(a), fresh_seeds=fresh)
             for a in learners for s in candidates[a] for seed in DECISION_SEEDS]
    log(f"decision: {len(specs)} runs ({', '.join(f'{len(candidates[a])} {a}' for a in learners)} candidates "
        f"x {len(DECISION_SEEDS)} seeds)")
    results = run_all(specs, pool, log)
    out: dict[str, Any] = {"score": "fresh", "seeds": DECISION_SEEDS}
    for algorithm in learners:
        rows = summarise_configs(results, algorithm, "fresh")
        checks: dict[LearnerSettings, dict[str, Any]] = {}

        def ok(row: dict[str, Any], algorithm: Algorithm = algorithm, checks=checks) -> bool:
            if admissible is None:
                return True
            s = settings_of(row)
            if s not in checks:
                checks[s] = admissible(algorithm, s)
                log(f"decision: {algorithm} {s.label()} admissible: {checks[s]['ok']}")
            return bool(checks[s]["ok"])

        out[algorithm] = {"finalists": rows, "chosen": choose_admissible(rows, "fresh", ok),
                          "checks": [{**asdict(s), **c} for s, c in checks.items()]}
    return out


def deployed_policy_settings(settings: LearnerSettings) -> Any:
    """The deliberation service's policy settings if ``settings`` were ``MAXQ_STAGE1``: every
    default taken from the preset follows it, the stage-1 hyper-parameters and stage 2's learning
    rate (by default stage 1's alpha), so that a check of stage 2 sees what the robot would run."""
    from services.deliberation.learned import LearnedPolicySettings

    return LearnedPolicySettings(**{f"stage1_{k}": v for k, v in asdict(settings).items()}, alpha=settings.alpha)


def personalises(algorithm: Algorithm, settings: LearnerSettings) -> dict[str, Any]:
    """Stage 2 from a stage-1 MAXQ policy trained with ``settings`` as the robot's is (seed 0,
    its budget): ``personalisation_games`` over ``PERSONALISATION_SEEDS`` people of each kind,
    ``ok`` when it is at most ``PERSONALISATION_MAX_GAMES``. Flat Q is not deployed: always ok."""
    if algorithm != "maxq":
        return {"ok": True}
    from services.deliberation.learned import ensure_stage1
    from services.deliberation.personalisation import personalisation_figures

    policy = deployed_policy_settings(settings)
    with tempfile.TemporaryDirectory(prefix="brian-decide-") as d:
        _, stage1 = ensure_stage1(policy, Path(d), seed=0)
        f = personalisation_figures(policy.model_copy(update={"stage1_file": stage1}), Path(d),
                                    PERSONALISATION_SEEDS, games=15)
    games = f["personalisation_games"]
    return {"ok": games is not None and games <= PERSONALISATION_MAX_GAMES, "personalisation_games": games,
            "settled": f["settled"], "median_games": f["median_games"]}


def render_sweep(result: dict[str, Any], console: Console) -> None:
    """The sweep's readable tables."""
    ranked_fresh = result.get("score") == "fresh"
    for algorithm in ("maxq", "flat"):
        part = result.get(algorithm)
        if part is None:
            continue
        for name, key in (("pass 1", "pass1"), ("finalists", "finalists")):
            if key not in part:
                continue  # the decision has one pass, its finalists
            rows = part[key]
            t = Table("alpha", "decay", "init", "eps floor", "alpha schedule", "gamma/s", "final return",
                      "fresh games", "episodes to converge", "per seed", "entries",
                      title=f"sweep {name}: {algorithm} (ranked by {result.get('score', 'curve')})")
            for row in rows:
                mark = " *" if name == "finalists" and row == part["chosen"] else ""
                t.add_row(f"{row['alpha']:g}", f"{row['epsilon_decay']:g}", f"{row['initial_value']:g}",
                          f"{row['epsilon_floor']:g}", _alpha_schedule(row), f"{row['gamma']:g}",
                          f"{row['final_return']:.1f}{'' if ranked_fresh else mark}",
                          "-" if row.get("fresh_return") is None else f"{row['fresh_return']:.1f}{mark if ranked_fresh else ''}",
                          _fmt(row["episodes_to_converge"]),
                          _list(row["per_seed_converge"]), str(row["table_entries"]))
            console.print(t)


# -- throughput ---------------------------------------------------------------------------------


def throughput(seconds: float = 10.0) -> dict[str, Any]:
    """Training steps/s of each learner's preset, single process, after a short warm-up."""
    out: dict[str, Any] = {"loadavg_1m_start": round(os.getloadavg()[0], 2)}
    for algorithm, settings in (("maxq", MAXQ_STAGE1), ("flat", FLAT_STAGE1)):
        env = make_env()
        agent = make_agent(algorithm, settings, 0, env)
        for episode in range(30):  # past the long, exploring first games
            agent.train_episode(env, seed=0 if episode == 0 else None)
        steps, spent = 0, 0.0
        while spent < seconds:
            start = time.perf_counter()
            steps += agent.train_episode(env).steps
            spent += time.perf_counter() - start
        out[algorithm] = round(steps / spent)
    out["loadavg_1m_end"] = round(os.getloadavg()[0], 2)
    return out


# -- main ---------------------------------------------------------------------------------------


def parse_args(argv: list[str] | None) -> argparse.Namespace:
    """Command-line options."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks.learning", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="A smoke run (two seeds, short budgets)")
    mode = ap.add_mutually_exclusive_group()
    mode.add_argument("--sweep", action="store_true", help="Run the hyper-parameter sweep instead")
    mode.add_argument("--sweep-schedules", action="store_true",
                      help="Sweep the schedule options (exploration floor, annealed alpha) over each learner's "
                           "best configurations of the --sweep grid")
    mode.add_argument("--sweep-discount", action="store_true",
                      help="Sweep the discount per second over each learner's schedules-sweep finalists")
    mode.add_argument("--decide", action="store_true",
                      help=f"The decision: each learner's DECISION_CANDIDATES on {len(DECISION_SEEDS)} learner seeds and "
                           f"{SWEEP_FRESH_GAMES} fresh games (always the fresh score); MAXQ's must also personalise "
                           "(stage 2, trained with the full budget even with --quick)")
    mode.add_argument("--throughput", action="store_true", help="Only measure training steps/s (run it when quiet)")
    ap.add_argument("--jobs", type=int, help="Worker processes (default: 2, or 1 on a 1-CPU machine)")
    ap.add_argument("--seeds", type=int, help="Number of reported seeds (from 0)")
    ap.add_argument("--learner", choices=("maxq", "flat", "both"), default="both",
                    help="With a sweep: sweep this learner only (default: both)")
    ap.add_argument("--score", choices=SWEEP_SCORES, default="fresh",
                    help=f"With a sweep: rank configurations by the final agent on {SWEEP_FRESH_GAMES} fresh games "
                         "(fresh, the default, which the presets' chain used) or by the curve's last 20%% on the "
                         "tuning games (curve, every sweep before session 9)")
    return ap.parse_args(argv)


def main(argv: list[str] | None = None) -> int:
    """Entry point."""
    args = parse_args(argv)
    console = Console(stderr=True)
    log = lambda s: print(f"[learning] {s}", file=sys.stderr, flush=True)  # noqa: E731
    if args.throughput:
        fig = {"benchmark": BENCHMARK, "steps_per_s": throughput(), "machine": machine_info()}
        console.print(f"training steps/s: {fig['steps_per_s']}")
        print(json.dumps(fig), flush=True)
        return 0
    plan = Plan.quick() if args.quick else Plan()
    if args.jobs:
        plan = replace(plan, jobs=max(1, args.jobs))
    if args.seeds:
        plan = replace(plan, seeds=tuple(range(args.seeds)))
    info = machine_info()
    t0 = time.perf_counter()
    pool = multiprocessing.get_context("fork").Pool(plan.jobs) if plan.jobs > 1 else None
    on_fire = pool.terminate if pool is not None else (lambda: None)
    sweeping = args.sweep or args.sweep_schedules or args.sweep_discount or args.decide
    watchdog = start_watchdog(plan.budget_s * (6 if sweeping else 1), on_fire, BENCHMARK)
    try:
        if sweeping:
            learners: tuple[Algorithm, ...] = ("maxq", "flat") if args.learner == "both" else (args.learner,)
            grid: dict[str, Any]
            if args.decide:
                result = decide(plan, pool, log, learners, admissible=personalises)
                grid = {"candidates": {a: [asdict(s) for s in DECISION_CANDIDATES[a]] for a in learners},
                        "personalisation_seeds": PERSONALISATION_SEEDS,
                        "personalisation_max_games": PERSONALISATION_MAX_GAMES}
                kind = "-decision"
            elif args.sweep_discount:
                result = sweep(plan, pool, log, learners, discount_grid, discount_bases, args.score)
                grid = {"bases": {a: [asdict(s) for s in discount_bases(a)] for a in learners},
                        "gamma_per_s": DISCOUNT_GAMMAS}
                kind = "-discount"
            elif args.sweep_schedules:
                result = sweep(plan, pool, log, learners, schedule_grid, schedule_bases, args.score)
                grid = {"bases": SCHEDULE_BASES, "epsilon_floor": SCHEDULE_EPSILON_FLOORS,
                        "alpha_floor_share": SCHEDULE_ALPHA_FLOORS,
                        "alpha_decay": {a: alpha_decay_for(plan.episodes(a)) for a in learners}}
                kind = "-schedules"
            else:
                result = sweep(plan, pool, log, learners, score=args.score)
                grid = {"alpha": SWEEP_ALPHAS, "epsilon_decay": SWEEP_DECAYS, "initial_value": SWEEP_INITS}
                kind = ""
            render_sweep(result, Console())
            out = {"benchmark": f"{BENCHMARK}-sweep{kind}",
                   "grid": grid,
                   "tuning_seeds": DECISION_SEEDS if args.decide else SWEEP_SEEDS,
                   "tuning_eval_seed_base": SWEEP_EVAL_BASE,
                   "fresh_games": SWEEP_FRESH_GAMES if args.score == "fresh" or args.decide else 0,
                   "fresh_seed_base": SWEEP_FRESH_BASE,
                   "tolerance": SWEEP_TOLERANCE, **result, "plan": asdict(plan.for_sweep()), "machine": info,
                   "total_s": round(time.perf_counter() - t0, 1)}
            print(json.dumps(out), flush=True)
            return 0
        results, rule_eval, rule_test = benchmark(plan, pool, log)
    except KeyboardInterrupt:
        print(json.dumps({"benchmark": BENCHMARK, "error": "interrupted"}))
        return 130
    finally:
        watchdog.cancel()
        if pool is not None:
            pool.terminate()
            pool.join()
    fig = figures(plan, results, rule_eval, rule_test, info, time.perf_counter() - t0)
    render(fig, Console())
    print(json.dumps(fig), flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
