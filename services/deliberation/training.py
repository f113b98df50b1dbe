"""Stage-1 offline training of the memory-game policy, and the MAXQ-against-flat-Q experiment.

Stage 1 of Brian 2.0 (paper §6.5-6.6) trains the behaviour policy off-line against the
simulated person (:class:`~services.deliberation.task.env.MemoryGameAssistEnv`: the bi-gram
user model and the error models) with the paper's rewards, and compares MAXQ-Q with flat
Q-learning by how fast each converges (the paper's Figure 5). This module is that procedure
as reusable functions: ``brian train`` (:mod:`services.deliberation.cli`) and
``benchmarks/learning.py`` are thin drivers over it.

The evaluation protocol (``docs/task-graph.md`` "Convergence"):

- Every ``eval_every`` training episodes (and once before training) the learner is frozen and
  plays ``eval_games`` games greedily (no exploration, no learning; MAXQ in recursive
  execution). The games are always the same ones: the environment is reset with the seeds
  ``eval_seed_base + k``, disjoint from the training games (the training environment is
  seeded once with the learner's seed and then runs on its own random stream).
- The learning curve is the mean greedy return of those games against training episodes.
- :func:`convergence_episode` turns a curve into "episodes to converge".

Nothing here reads configuration or writes outside the directory it is given.
"""

from __future__ import annotations

import csv
import dataclasses
import json
import math
import random
import statistics
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field
from pathlib import Path
from typing import Literal

from services.deliberation.maxq import (
    ExecutionMode,
    FlatQAgent,
    FlatQHParams,
    MaxQAgent,
    MaxQHParams,
    Schedule,
    save_agent,
)
from services.deliberation.task.baseline import RuleTaskPolicy
from services.deliberation.task.env import MemoryGameAssistEnv
from services.deliberation.task.models import UserModel
from services.deliberation.task.graph import memory_game_graph

__all__ = [
    "ALGORITHMS",
    "CONVERGENCE_BAND",
    "CONVERGENCE_TAIL",
    "CONVERGENCE_WINDOW",
    "FLAT_STAGE1",
    "MAXQ_STAGE1",
    "MAXQ_STAGE1_EPISODES",
    "REFRESH_EPISODES",
    "REFRESH_EPSILON",
    "Algorithm",
    "Curve",
    "EvalProtocol",
    "EvalResult",
    "LearnerSettings",
    "TrainOptions",
    "TrainResult",
    "convergence_episode",
    "evaluate_agent",
    "evaluate_rule_policy",
    "final_return",
    "learning_curve",
    "make_agent",
    "make_env",
    "moving_average",
    "plot_curves",
    "refresh_root_values",
    "simulate_interaction_log",
    "train_stage1",
    "write_curves_csv",
]

Algorithm = Literal["maxq", "flat"]
ALGORITHMS: tuple[Algorithm, ...] = ("maxq", "flat")
LABELS = {"maxq": "MAXQ-Q", "flat": "flat Q-learning"}

CONVERGENCE_BAND = 10.0
"""Half-width of the convergence band, in return units: half of one undesired action (-20)."""
CONVERGENCE_WINDOW = 5
"""Evaluation points in the trailing moving average the band is checked on."""
CONVERGENCE_TAIL = 0.2
"""Share of the evaluation points, at the end of the run, whose mean is the final return."""


@dataclass(frozen=True)
class LearnerSettings:
    """The swept hyper-parameters of one learner (the same grid serves MAXQ and flat Q).

    Every schedule counts the learner's completed training episodes (``ScheduleUnit.EPISODE``),
    the one clock the two learners share: a MAXQ "visit" counts entries into one task, a flat-Q
    "visit" counts every decision, so visit-unit schedules would not mean the same for both.

    Parameters:
        alpha: Learning rate at the start (constant unless ``alpha_decay < 1``).
        epsilon_decay: Per-episode factor of the exponential epsilon schedule, which starts
            at 1 (MAXQ: at the Root, 1st and 2nd level; the 3rd level is greedy, paper §6.5).
        initial_value: Value of every table entry not yet updated (both learners).
        gamma: Discount per second of interaction (SMDP durations from the env: a step of d
            seconds discounts what follows it by ``gamma**d``); 1 is the paper's undiscounted
            "cost of finishing the game". It changes what the learner learns, never how it is
            measured: evaluations are always the undiscounted game return.
        epsilon_floor: The exploration floor: epsilon is
            ``epsilon_floor + (1 - epsilon_floor) * epsilon_decay**episode``, so that the
            learner keeps trying (and so keeps updating the values of) the choices its greedy
            policy has stopped making. 0 (the default) is the plain exponential decay to 0.
        alpha_decay: Per-episode factor of an exponentially annealed learning rate,
            ``alpha_floor + (alpha - alpha_floor) * alpha_decay**episode`` (the schedules'
            standard exponential shape, on the same clock as epsilon): a large step early,
            while values move far, and a small one late, which averages the person's noise
            instead of following it. 1 (the default) is a constant ``alpha``.
        alpha_floor: The learning rate the annealed one approaches (ignored when
            ``alpha_decay`` is 1); below ``alpha``.
    """

    alpha: float = 0.2
    epsilon_decay: float = 0.99
    initial_value: float = 0.0
    gamma: float = 1.0
    epsilon_floor: float = 0.0
    alpha_decay: float = 1.0
    alpha_floor: float = 0.0

    def __post_init__(self) -> None:
        if not 0.0 <= self.epsilon_floor < 1.0:
            raise ValueError(f"epsilon_floor must be in [0, 1), got {self.epsilon_floor}")
        if not 0.0 < self.alpha_decay <= 1.0:
            raise ValueError(f"alpha_decay must be in (0, 1], got {self.alpha_decay}")
        if self.alpha_decay < 1.0 and not 0.0 <= self.alpha_floor <= self.alpha:
            raise ValueError(f"alpha_floor must be in [0, alpha={self.alpha}], got {self.alpha_floor}")

    def epsilon(self) -> Schedule:
        """The exploration schedule: from 1 towards ``epsilon_floor`` by ``epsilon_decay`` per episode."""
        return Schedule.exponential(start=1.0, end=self.epsilon_floor, decay=self.epsilon_decay)

    def alpha_schedule(self) -> Schedule:
        """The learning-rate schedule: constant ``alpha``, or annealed towards ``alpha_floor``."""
        if self.alpha_decay == 1.0:
            return Schedule.constant(self.alpha)
        return Schedule.exponential(start=self.alpha, end=self.alpha_floor, decay=self.alpha_decay)

    def maxq_hparams(self) -> MaxQHParams:
        """These settings as MAXQ-Q hyper-parameters (3rd level greedy)."""
        eps = self.epsilon()
        return MaxQHParams(
            gamma=self.gamma,
            alpha=self.alpha_schedule(),
            epsilon_by_level=(eps, eps, eps, Schedule.constant(0.0)),
            initial_value=self.initial_value,
        )

    def flat_hparams(self) -> FlatQHParams:
        """These settings as flat Q-learning hyper-parameters (the same schedules as MAXQ's)."""
        return FlatQHParams(gamma=self.gamma, alpha=self.alpha_schedule(), epsilon=self.epsilon(),
                            initial_value=self.initial_value)

    def label(self) -> str:
        """A short label (``alpha=0.2 decay=0.99 init=0``, and any schedule option or discount set)."""
        text = f"alpha={self.alpha:g} decay={self.epsilon_decay:g} init={self.initial_value:g}"
        if self.epsilon_floor:
            text += f" eps_floor={self.epsilon_floor:g}"
        if self.alpha_decay != 1.0:
            text += f" alpha_decay={self.alpha_decay:g} alpha_floor={self.alpha_floor:g}"
        if self.gamma != 1.0:
            text += f" gamma={self.gamma:g}"
        return text


# Chosen by ``python -m benchmarks.learning --decide`` (session 9) among the finalists of the sweeps
# ``--sweep`` (alpha, decay, initial value), ``--sweep-schedules`` (exploration floor, annealed
# alpha) and ``--sweep-discount`` (the discount per second), all scored on fresh games, and each
# learner's preset before them: the same grids, candidates' construction and rule for both
# learners, and for MAXQ, whose preset is the robot's stage 1, the condition that stage 2
# personalises from it (docs/task-graph.md, "The fresh-scored chain and the decision"). MAXQ's is
# the incumbent, first chosen by the curve-scored sweeps (docs/task-graph.md, "The sweep", "The
# schedules sweep", "The discount sweep").
MAXQ_STAGE1 = LearnerSettings(alpha=0.1, epsilon_decay=0.995, initial_value=1.0, epsilon_floor=0.05,
                              alpha_decay=0.9985, alpha_floor=0.0, gamma=0.9)
"""MAXQ-Q's stage-1 hyper-parameters."""
MAXQ_STAGE1_EPISODES = 2000
"""MAXQ-Q's stage-1 training budget: the one the sweeps chose :data:`MAXQ_STAGE1` for (at the
end, epsilon 0.05 + 0.95 * 0.995**2000, 0.05 to 4 decimals, and alpha 0.1 * 0.9985**2000, about
0.005)."""
REFRESH_EPISODES = 0
"""Episodes of :func:`refresh_root_values` at the end of stage 1: none since the discounted
presets. It was 300, for stage 2's sake, when undiscounted stage-1 policies left the families
the greedy policy stopped choosing valued 14-16 too low. With :data:`MAXQ_STAGE1` they are
within 1 of each other without it, and its 300 games at a constant alpha of 0.1 cost the greedy
policy 17 per game on the learning benchmark's test games (49.8 to 32.6; ``docs/task-graph.md``,
"The refresh, measured as deployed"), with ``personalisation_games`` 1.0 either way."""
REFRESH_EPSILON = 0.3
"""The Root's exploration in :func:`refresh_root_values` (the on-line stage's)."""
REFRESH_SEED_BASE = 6_000_000
"""The refresh games' environment is seeded with this plus the learner's seed: disjoint from the
training seeds, the evaluation and sweep games (``1_000_000 + k``, ``2_000_000 + k``) and the
learning benchmark's test and further games (``3_000_000 + k`` to ``5_000_000 + k`` and
``7_000_000 + k``; it was ``3_000_000``, which overlapped the test games while the refresh ran)."""
FLAT_STAGE1 = LearnerSettings(alpha=0.05, epsilon_decay=0.99975, initial_value=0.0)
"""Flat Q-learning's stage-1 hyper-parameters (until session 9 alpha 0.025, an exploration floor of
0.02 and 0.99 per second: the decision's incumbent)."""


@dataclass(frozen=True)
class EvalProtocol:
    """How learning curves are measured.

    Parameters:
        every: Training episodes between two greedy evaluations.
        games: Games per evaluation.
        seed_base: Evaluation game ``k`` is reset with seed ``seed_base + k``.
    """

    every: int = 10
    games: int = 20
    seed_base: int = 1_000_000

    def seeds(self) -> list[int]:
        """The evaluation games' seeds."""
        return [self.seed_base + k for k in range(self.games)]


@dataclass(frozen=True)
class EvalResult:
    """A policy's greedy play of a set of games.

    Parameters:
        mean_return: Mean undiscounted return per game.
        undesired: Mean number of undesired actions per game.
        steps: Mean number of primitive actions (interactions) per game.
        truncated: Share of games cut by the step limit.
        questions: Mean number of help questions the person asked per game.
        returns: The per-game returns.
    """

    mean_return: float
    undesired: float
    steps: float
    truncated: float
    questions: float = 0.0
    returns: tuple[float, ...] = ()


@dataclass
class Curve:
    """One learner's learning curve (one training seed).

    Parameters:
        algorithm: ``maxq`` or ``flat``.
        seed: The learner's seed (exploration and training games).
        settings: Its hyper-parameters.
        episodes: Training episodes before each evaluation (0 first).
        returns: Mean greedy return of the evaluation games at each point.
        undesired: Mean undesired actions per evaluation game at each point.
        entries: Table entries stored at each point.
        train_steps: Primitive steps taken in training.
        train_seconds: Wall time spent in training episodes (evaluation excluded).
    """

    algorithm: Algorithm
    seed: int
    settings: LearnerSettings
    episodes: list[int] = field(default_factory=list)
    returns: list[float] = field(default_factory=list)
    undesired: list[float] = field(default_factory=list)
    entries: list[int] = field(default_factory=list)
    train_steps: int = 0
    train_seconds: float = 0.0

    @property
    def steps_per_s(self) -> float:
        """Training throughput (primitive steps per second of training)."""
        return self.train_steps / self.train_seconds if self.train_seconds > 0 else math.nan

    def converged_at(self, band: float = CONVERGENCE_BAND) -> int | None:
        """Episodes to converge (:func:`convergence_episode`)."""
        return convergence_episode(self.episodes, self.returns, band=band)

    def final_return(self) -> float:
        """Final greedy return (:func:`final_return`)."""
        return final_return(self.returns)


def make_env(reward_mode: str = "stage1") -> MemoryGameAssistEnv:
    """A memory-game environment with the shipped user and error models."""
    return MemoryGameAssistEnv(reward_mode=reward_mode)


def make_agent(algorithm: Algorithm, settings: LearnerSettings, seed: int,
               env: MemoryGameAssistEnv | None = None) -> MaxQAgent | FlatQAgent:
    """A fresh learner for the memory game.

    Args:
        algorithm: ``maxq`` (over :func:`memory_game_graph`) or ``flat``.
        settings: Its hyper-parameters.
        seed: The learner's seed.
        env: The environment (sizes the flat learner's action space).

    Raises:
        ValueError: For an unknown algorithm.
    """
    if algorithm == "maxq":
        return MaxQAgent(memory_game_graph(), settings.maxq_hparams(), seed=seed)
    if algorithm == "flat":
        return FlatQAgent.for_env(env or make_env(), settings.flat_hparams(), seed=seed)
    raise ValueError(f"algorithm is one of {list(ALGORITHMS)}, not {algorithm!r}")


def refresh_root_values(agent: MaxQAgent, seed: int, episodes: int = REFRESH_EPISODES,
                        epsilon: float = REFRESH_EPSILON) -> MaxQAgent:
    """Bring the Root's value of every behaviour family up to date with the trained policy.

    Stage 1 no longer runs it by default (:data:`REFRESH_EPISODES` is 0, which says why); what
    follows is why it was added, for undiscounted stage-1 policies.

    Exploration decays to almost nothing by about episode 600 while the policy keeps improving,
    and MAXQ-Q updates ``C(Root, s, family)`` only when that family is played in ``s``. So the
    families the greedy policy does not choose keep the values of an early, worse policy: after
    2,000 episodes, with two unmatched cards up and the person stressed, Instruct and Help were
    valued 14-16 below Encourage where playing them (and then the policy) is worth 1-3 less.
    Stage 2 compares families by these values, and no relief reward of 10 could overcome such a
    gap. These episodes play the trained policy with the Root exploring at a constant
    ``epsilon`` (every level below greedy, as on-line), learning at a constant rate, the start
    of the agent's own learning-rate schedule (its ``alpha``, which is also the on-line stage's
    default rate): an annealed schedule has fallen to near its floor by the end of stage 1, too
    small to move values that are 10-15 off in 300 games. So every family's value becomes that
    of the policy which follows it. For a constant-alpha agent this is its own rate, as before.

    Args:
        agent: A trained stage-1 agent; its tables are updated in place.
        seed: The learner's seed (the games are seeded with ``REFRESH_SEED_BASE + seed``).
        episodes: Refresh games.
        epsilon: The Root's exploration.

    Returns:
        ``agent``, with its episode and visit counters advanced.
    """
    greedy = Schedule.constant(0.0)
    levels = (Schedule.constant(epsilon),) + (greedy,) * (len(agent.hparams.epsilon_by_level) - 1)
    hparams = dataclasses.replace(agent.hparams, epsilon_by_level=levels, epsilon_by_task=(),
                                  alpha=Schedule.constant(agent.hparams.alpha.start))
    refresher = MaxQAgent(agent.graph, hparams, seed=REFRESH_SEED_BASE + seed)
    refresher.restore(agent.tables, agent.episodes_trained, agent.visits)
    env = make_env()
    for episode in range(episodes):
        refresher.train_episode(env, seed=REFRESH_SEED_BASE + seed if episode == 0 else None)
    agent.restore(refresher.tables, refresher.episodes_trained, refresher.visits)
    return agent


def _summarise(returns: list[float], undesired: list[int], steps: list[int], truncated: list[bool],
               questions: list[int]) -> EvalResult:
    n = len(returns)
    return EvalResult(
        mean_return=sum(returns) / n,
        undesired=sum(undesired) / n,
        steps=sum(steps) / n,
        truncated=sum(truncated) / n,
        questions=sum(questions) / n,
        returns=tuple(returns),
    )


def evaluate_agent(agent: MaxQAgent | FlatQAgent, env: MemoryGameAssistEnv, seeds: Sequence[int],
                   mode: ExecutionMode | str = ExecutionMode.RECURSIVE) -> EvalResult:
    """Greedy play (no exploration, no learning) of the games ``seeds``.

    Args:
        agent: A learner.
        env: The environment (reset with each seed).
        seeds: One game per seed.
        mode: MAXQ's execution: recursive (the default, as in training) or hierarchical
            greedy (re-decided from the Root before every primitive). Ignored for flat Q.
    """
    if not seeds:
        raise ValueError("evaluate_agent needs at least one game seed")
    kwargs = {"mode": mode} if isinstance(agent, MaxQAgent) else {}
    returns, undesired, steps, truncated, questions = [], [], [], [], []
    for seed in seeds:
        stats = agent.run_episode(env, learn=False, explore=False, seed=seed, **kwargs)
        returns.append(stats.episode_return)
        undesired.append(env.stats["undesired"])
        steps.append(stats.steps)
        truncated.append(stats.truncated)
        questions.append(env.stats["questions"])
    return _summarise(returns, undesired, steps, truncated, questions)


def evaluate_rule_policy(env: MemoryGameAssistEnv, seeds: Sequence[int]) -> EvalResult:
    """The backbone's rule policy on the games ``seeds`` (the benchmarks' baseline).

    Args:
        env: The environment (reset with each seed).
        seeds: One game per seed.
    """
    if not seeds:
        raise ValueError("evaluate_rule_policy needs at least one game seed")
    policy = RuleTaskPolicy()
    returns, undesired, steps, truncated, questions = [], [], [], [], []
    for seed in seeds:
        obs, _ = env.reset(seed=seed)
        total, n, done, cut = 0.0, 0, False, False
        while not done:
            obs, reward, terminated, cut, _ = env.step(policy.act(obs))
            total += float(reward)
            n += 1
            done = terminated or cut
        returns.append(total)
        undesired.append(env.stats["undesired"])
        steps.append(n)
        truncated.append(bool(cut))
        questions.append(env.stats["questions"])
    return _summarise(returns, undesired, steps, truncated, questions)


ProgressCallback = Callable[[int, float | None], None]
"""Called after every training episode with (episodes done, latest evaluation return or None)."""


def learning_curve(
    algorithm: Algorithm,
    settings: LearnerSettings,
    seed: int,
    episodes: int,
    protocol: EvalProtocol = EvalProtocol(),
    on_episode: ProgressCallback | None = None,
) -> tuple[Curve, MaxQAgent | FlatQAgent]:
    """Trains one learner for ``episodes`` games, evaluating it greedily along the way.

    Args:
        algorithm: ``maxq`` or ``flat``.
        settings: Hyper-parameters.
        seed: The learner's seed; the training environment is reset with it once, then
            continues on its own random stream (each training game is a new game).
        episodes: Training episodes.
        protocol: Evaluation protocol.
        on_episode: Progress callback.

    Returns:
        The curve and the trained learner.
    """
    if episodes <= 0:
        raise ValueError(f"episodes must be positive, got {episodes}")
    train_env, eval_env = make_env(), make_env()
    agent = make_agent(algorithm, settings, seed, train_env)
    curve = Curve(algorithm, seed, settings)
    eval_seeds = protocol.seeds()

    def evaluate(done: int) -> float:
        result = evaluate_agent(agent, eval_env, eval_seeds)
        curve.episodes.append(done)
        curve.returns.append(result.mean_return)
        curve.undesired.append(result.undesired)
        curve.entries.append(agent.table_entries())
        return result.mean_return

    evaluate(0)
    for episode in range(episodes):
        start = time.perf_counter()
        stats = agent.train_episode(train_env, seed=seed if episode == 0 else None)
        curve.train_seconds += time.perf_counter() - start
        curve.train_steps += stats.steps
        done = episode + 1
        latest = evaluate(done) if done % protocol.every == 0 or done == episodes else None
        if on_episode is not None:
            on_episode(done, latest)
    return curve, agent


def final_return(returns: Sequence[float], tail: float = CONVERGENCE_TAIL) -> float:
    """The final return of a curve: the mean of its last ``tail`` share of points.

    Args:
        returns: The curve's evaluation returns.
        tail: Share of points (at least one).
    """
    if not returns:
        raise ValueError("an empty curve has no final return")
    n = max(1, round(len(returns) * tail))
    return statistics.fmean(returns[-n:])


def moving_average(values: Sequence[float], window: int = CONVERGENCE_WINDOW) -> list[float]:
    """Trailing moving average (shorter windows at the start)."""
    out, total = [], 0.0
    for i, v in enumerate(values):
        total += v
        if i >= window:
            total -= values[i - window]
        out.append(total / min(i + 1, window))
    return out


def convergence_episode(
    episodes: Sequence[int],
    returns: Sequence[float],
    *,
    band: float = CONVERGENCE_BAND,
    window: int = CONVERGENCE_WINDOW,
    tail: float = CONVERGENCE_TAIL,
) -> int | None:
    """Episodes to converge: the first evaluation point after which the curve stays converged.

    The curve is smoothed by a trailing moving average over ``window`` evaluation points;
    it has converged at point ``i`` if the smoothed return at ``i`` and at every later point
    lies within ``band`` (absolute, in return units) of the final return
    (:func:`final_return`). An absolute band because returns cross zero and can be positive,
    so that a share of the final return means nothing, and the untrained policy's return
    (thousands below zero when it never ends the game) would make a share of the spread
    meaninglessly wide.

    Args:
        episodes: Training episodes at each evaluation point.
        returns: The evaluation returns.
        band: Half-width of the band.
        window: Moving-average window, in points.
        tail: Share of points averaged into the final return.

    Returns:
        The training episodes at the converged point, or None if even the last point is
        outside the band.
    """
    if len(episodes) != len(returns):
        raise ValueError("episodes and returns differ in length")
    if not returns:
        return None
    target = final_return(returns, tail)
    smooth = moving_average(returns, window)
    converged: int | None = None
    for ep, value in zip(episodes, smooth):
        if abs(value - target) <= band:
            if converged is None:
                converged = ep
        else:
            converged = None
    return converged


# -- CSV and plot -------------------------------------------------------------------------------

CSV_FIELDS = ("algorithm", "seed", "episode", "eval_return", "eval_undesired", "table_entries", "alpha",
              "epsilon_decay", "initial_value", "epsilon_floor", "alpha_decay", "alpha_floor", "gamma")


def write_curves_csv(curves: Sequence[Curve], path: Path) -> Path:
    """Writes learning curves in long form, one row per (algorithm, seed, evaluation point).

    Args:
        curves: The curves.
        path: The CSV file.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w", newline="") as handle:
        writer = csv.writer(handle)
        writer.writerow(CSV_FIELDS)
        for c in curves:
            for ep, ret, und, ent in zip(c.episodes, c.returns, c.undesired, c.entries):
                writer.writerow((c.algorithm, c.seed, ep, f"{ret:.3f}", f"{und:.3f}", ent, c.settings.alpha,
                                 c.settings.epsilon_decay, c.settings.initial_value, c.settings.epsilon_floor,
                                 c.settings.alpha_decay, c.settings.alpha_floor, c.settings.gamma))
    return path


def _band(curves: Sequence[Curve]) -> tuple[list[int], list[float], list[float], list[float]]:
    # Curves of one algorithm share their evaluation grid; a shorter one truncates the band.
    n = min(len(c.episodes) for c in curves)
    xs = curves[0].episodes[:n]
    cols = [[c.returns[i] for c in curves] for i in range(n)]
    return xs, [statistics.fmean(col) for col in cols], [min(col) for col in cols], [max(col) for col in cols]


def plot_curves(curves: Sequence[Curve], path: Path, *, rule_return: float | None = None,
                title: str = "Memory game, stage 1: MAXQ-Q against flat Q-learning") -> Path:
    """Draws the paper's Figure 5: greedy evaluation return against training episodes.

    One line per algorithm (mean over seeds) with the min-max spread over seeds shaded, the
    episodes to converge of the mean curve marked, and the rule policy as a reference line.
    The x axis is logarithmic (the first point after 0 onwards), since flat Q needs many
    times more episodes; the y axis is clipped near the worst trained return, because the
    untrained greedy policies lose thousands.

    Args:
        curves: Curves of one or both algorithms, any number of seeds each.
        path: The PNG file.
        rule_return: The rule policy's mean return on the same evaluation games.
        title: The figure's title.
    """
    from matplotlib.figure import Figure  # imported here: plotting is the only user
    from matplotlib.ticker import FuncFormatter, NullFormatter

    fig = Figure(figsize=(8, 4.8), dpi=110)
    ax = fig.add_subplot()
    colours = {"maxq": "tab:blue", "flat": "tab:orange"}
    lows = []
    for algorithm in ALGORITHMS:
        group = [c for c in curves if c.algorithm == algorithm]
        if not group:
            continue
        xs, mean, lo, hi = _band(group)
        keep = [i for i, x in enumerate(xs) if x > 0]
        x = [xs[i] for i in keep]
        colour = colours[algorithm]
        ax.plot(x, [mean[i] for i in keep], color=colour,
                label=f"{LABELS[algorithm]} ({group[0].settings.label()}, {len(group)} seeds)")
        ax.fill_between(x, [lo[i] for i in keep], [hi[i] for i in keep], color=colour, alpha=0.2, linewidth=0)
        conv = convergence_episode(xs, mean)
        if conv:
            ax.axvline(conv, color=colour, linestyle=":", linewidth=1)
            ax.annotate(f"converged: {conv}", (conv, 0.98), xycoords=("data", "axes fraction"), color=colour,
                        rotation=90, fontsize=8, ha="right", va="top")
        tail = mean[len(mean) // 2:]
        lows.append(min(tail) if tail else min(mean))
    if rule_return is not None:
        ax.axhline(rule_return, color="grey", linestyle="--", linewidth=1, label=f"rule policy ({rule_return:.1f})")
        lows.append(rule_return)
    ax.set_xscale("log")
    ax.xaxis.set_major_formatter(FuncFormatter(lambda x, _: f"{x:g}"))
    ax.xaxis.set_minor_formatter(NullFormatter())
    top = max(max(c.returns) for c in curves)
    if rule_return is not None:
        top = max(top, rule_return)
    if lows:
        ax.set_ylim(min(lows) - 150, top + 20)
    ax.set_xlabel("training episodes (games)")
    ax.set_ylabel("greedy evaluation return per game")
    ax.set_title(title, fontsize=10)
    ax.grid(True, which="both", alpha=0.3)
    ax.legend(loc="lower right", fontsize=8)
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(path)
    return path


# -- brian train --------------------------------------------------------------------------------


@dataclass(frozen=True)
class TrainOptions:
    """What ``brian train`` does.

    Parameters:
        out_dir: Where the policy, the CSV and the PNG go.
        seeds: Training seeds; the policy file is the first seed's MAXQ agent.
        maxq_episodes: MAXQ-Q training episodes per seed.
        flat_episodes: Flat Q-learning episodes per seed (0: no comparison).
        maxq: MAXQ-Q's hyper-parameters.
        flat: Flat Q-learning's hyper-parameters.
        maxq_eval_every: Episodes between MAXQ evaluations.
        flat_eval_every: Episodes between flat-Q evaluations.
        eval_games: Games per evaluation.
        eval_seed_base: Seed of the first evaluation game.
        refresh_episodes: :func:`refresh_root_values` games before the policy is saved.
    """

    out_dir: Path
    seeds: tuple[int, ...] = (0, 1, 2)
    maxq_episodes: int = 600
    flat_episodes: int = 6000
    maxq: LearnerSettings = MAXQ_STAGE1
    flat: LearnerSettings = FLAT_STAGE1
    maxq_eval_every: int = 10
    flat_eval_every: int = 100
    eval_games: int = 20
    eval_seed_base: int = 1_000_000
    refresh_episodes: int = REFRESH_EPISODES

    def __post_init__(self) -> None:
        if not self.seeds:
            raise ValueError("at least one training seed is needed")
        if self.maxq_episodes <= 0 or self.flat_episodes < 0:
            raise ValueError("maxq_episodes must be positive and flat_episodes non-negative")

    def protocol(self, algorithm: Algorithm) -> EvalProtocol:
        """The evaluation protocol of ``algorithm``."""
        every = self.maxq_eval_every if algorithm == "maxq" else self.flat_eval_every
        return EvalProtocol(every=every, games=self.eval_games, seed_base=self.eval_seed_base)


@dataclass
class TrainResult:
    """What ``brian train`` wrote and measured.

    Parameters:
        policy: The saved MAXQ policy file.
        csv: The learning-curve CSV.
        plot: The Figure-5 PNG.
        curves: Every learning curve.
        rule: The rule policy on the evaluation games.
        seconds: Wall time of the whole run.
    """

    policy: Path
    csv: Path
    plot: Path
    curves: list[Curve]
    rule: EvalResult
    seconds: float

    def summary(self) -> dict[str, dict[str, float | int | None]]:
        """Per algorithm: median episodes to converge, mean final return, entries, steps/s."""
        out: dict[str, dict[str, float | int | None]] = {}
        for algorithm in ALGORITHMS:
            group = [c for c in self.curves if c.algorithm == algorithm]
            if not group:
                continue
            conv = [c.converged_at() for c in group]
            known = [x for x in conv if x is not None]
            out[algorithm] = {
                "episodes_to_converge": statistics.median(known) if len(known) == len(conv) else None,
                "final_return": statistics.fmean(c.final_return() for c in group),
                "table_entries": statistics.fmean(c.entries[-1] for c in group),
                "steps_per_s": statistics.fmean(c.steps_per_s for c in group),
            }
        return out


def train_stage1(
    options: TrainOptions,
    on_start: Callable[[str, int], None] | None = None,
    on_episode: ProgressCallback | None = None,
) -> TrainResult:
    """Stage-1 off-line training: MAXQ-Q (and flat Q for Figure 5) on every seed.

    Writes into ``options.out_dir``: ``maxq_policy.json.gz`` (the first seed's MAXQ agent after
    :func:`refresh_root_values`, :func:`~services.deliberation.maxq.save_agent`), ``learning_curve.csv``
    (:func:`write_curves_csv`) and ``learning_curve.png`` (:func:`plot_curves`).

    Args:
        options: What to train.
        on_start: Called before each run with (a label, its episodes).
        on_episode: Called after each training episode (see :data:`ProgressCallback`).
    """
    started = time.perf_counter()
    out = Path(options.out_dir)
    out.mkdir(parents=True, exist_ok=True)
    curves: list[Curve] = []
    policy_path = out / "maxq_policy.json.gz"
    runs: list[tuple[Algorithm, LearnerSettings, int]] = [("maxq", options.maxq, options.maxq_episodes)]
    if options.flat_episodes:
        runs.append(("flat", options.flat, options.flat_episodes))
    for algorithm, settings, episodes in runs:
        for seed in options.seeds:
            if on_start is not None:
                on_start(f"{LABELS[algorithm]} seed {seed}", episodes)
            curve, agent = learning_curve(algorithm, settings, seed, episodes, options.protocol(algorithm),
                                          on_episode)
            curves.append(curve)
            if algorithm == "maxq" and seed == options.seeds[0]:
                save_agent(refresh_root_values(agent, seed, episodes=options.refresh_episodes), policy_path)
    rule = evaluate_rule_policy(make_env(), options.protocol("maxq").seeds())
    csv_path = write_curves_csv(curves, out / "learning_curve.csv")
    plot_path = plot_curves(curves, out / "learning_curve.png", rule_return=rule.mean_return)
    return TrainResult(policy_path, csv_path, plot_path, curves, rule, time.perf_counter() - started)


def simulate_interaction_log(path: Path, *, games: int, seed: int = 0, user_model: UserModel | None = None) -> int:
    """Writes a JSON-lines interaction log of the simulated person facing a uniformly random robot.

    Each line is ``{"robot": <kind the person reacted to>, "person": <what they did>}``, the
    format :func:`~services.deliberation.task.models.read_interaction_log` reads. A random robot
    visits every robot action kind, so every bi-gram row gets data.

    Args:
        path: The file to write.
        games: Games to simulate (game ``k`` is reset with seed ``seed + k``).
        seed: Seed of the first game and of the robot's choices.
        user_model: The simulated person (default: the shipped model).

    Returns:
        The number of interactions written.
    """
    rng = random.Random(seed)
    env = MemoryGameAssistEnv(user_model=user_model)
    n = 0
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    with path.open("w") as handle:
        for k in range(games):
            env.reset(seed=seed + k)
            done = False
            while not done:
                _, _, terminated, truncated, info = env.step(rng.randrange(env.action_space.n))
                handle.write(json.dumps({"robot": info["kind"], "person": info["person_act"]}) + "\n")
                n += 1
                done = terminated or truncated
    return n
