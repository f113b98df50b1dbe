"""How fast on-line learning (stage 2) makes a person's policy their own, measured off-line.

A simulated person with a hidden preference (the behaviour family that relieves their stress)
plays game after game with :class:`MaxQPolicy`, driven through the same ``choose`` path as the
live service, observing only what the robot would observe: its user-state reading is right 80 %
of the time, and its heart-rate rise over baseline is the simulated person's heart rate
(:class:`common.sim.affect.HeartRateModel` with the profile's resting rate, noise, drift, wander,
breathing, lag, dropouts and artefacts) read through physio's pipeline
(:class:`services.physio.pipeline.HeartRatePipeline`: 2 Hz, artefact filter, a baseline of the
first 10 valid samples of the game), see :class:`SimulatedHeart`. After each game we ask which
family the person's policy now prefers in the probe situation "cards just turned over do not
match, and the person is stressed" (the one situation where encouragement, instruction and help
all have a fitting line: comfort, "turn them back", a hint). We also count how much of each game the person spends stressed (their true state),
the outcome the preference is for.
"""

from __future__ import annotations

import math
import random
import statistics
from collections.abc import Sequence
from dataclasses import dataclass, field
from typing import Any

from common.sim import load_profile
from common.sim.affect import HeartRateModel
from common.sim.profile import PersonProfile
from services.deliberation.clarification import Request
from services.deliberation.learned import LearnedPolicySettings, MaxQPolicy
from services.deliberation.policy import Situation
from services.deliberation.task.env import MemoryGameAssistEnv
from services.deliberation.task.spaces import (
    ANSWER_KNOWN,
    FACE_UP,
    HUMAN_ACT,
    HUMAN_ACTS,
    MATCH,
    USER_STATE,
    USER_STATES,
    PRIMITIVES,
    A,
)
from services.physio.pipeline import Arousal, HeartRatePipeline
from services.physio.pipeline_config import PipelineConfig

_NS = 1_000_000_000
BASELINE_LEAD_S = 6.0
"""Seconds of heart rate before the first interaction (the greeting): physio's baseline is taken then."""

PROBE = {"human_act": "flip", "face_up": 2, "match": 0, "answer_known": 0, "user_state": "stressed",
         "last_robot": "instruct_flip_cards"}
PREFERENCES = {"relieved_by_help": "Help", "relieved_by_instruction": "Instruct",
               "relieved_by_encouragement": "Encourage"}


def situation_of(obs, robot: str = "sim", arousal_rise_bpm: float | None = None,
                 world_s: float | None = None) -> Situation:
    """The live situation the service would build for a task observation (at ``world_s``)."""
    act = HUMAN_ACTS[int(obs[HUMAN_ACT])]
    request = Request(act[4:], (), 1.0) if act.startswith("ask_") else None
    return Situation("request" if request else "interaction", int(obs[FACE_UP]), bool(obs[MATCH]),
                     USER_STATES[int(obs[USER_STATE])], request, human_act=act,
                     answer_known=bool(obs[ANSWER_KNOWN]), robot=robot, arousal_rise_bpm=arousal_rise_bpm,
                     world_s=world_s)


class _EnvAffect:
    """The task environment's person as :class:`HeartRateModel` wants it: stress and excitement at a time.

    The environment changes stress per interaction (a behaviour's relief when the robot starts
    it, then a decay factor and, on a mismatch, a rise when the person acts). In time, an
    interaction starts with the robot's behaviour and lasts the environment's ``duration``; the
    decay is spread over it exponentially, so the levels at the next interaction are the
    environment's own.
    """

    def __init__(self) -> None:
        self.t0, self.s0, self.e0, self.dt = 0.0, 0.0, 0.0, math.inf
        self.s_decay = self.e_decay = 1.0

    def segment(self, t0: float, stress: float, excitement: float, dt: float, s_decay: float, e_decay: float) -> None:
        self.t0, self.s0, self.e0, self.dt, self.s_decay, self.e_decay = t0, stress, excitement, dt, s_decay, e_decay

    def at(self, t: float) -> tuple[float, float]:
        x = min(1.0, max(0.0, (t - self.t0) / self.dt)) if math.isfinite(self.dt) else 0.0
        return self.s0 * self.s_decay**x, self.e0 * self.e_decay**x


class SimulatedHeart:
    """The person's heart rate as the robot reads it, for one game of the task environment.

    :class:`common.sim.affect.HeartRateModel` (the profile's heart) follows the environment's
    stress and excitement in time (:class:`_EnvAffect`); it is sampled at 2 Hz into physio's
    :class:`~services.physio.pipeline.HeartRatePipeline`, whose ``start_game`` is called
    :data:`BASELINE_LEAD_S` before the first interaction, so the baseline is the mean of the
    first 10 valid samples, as live. :meth:`rise` is the latest ``delta_bpm`` (None while
    unknown), what physio publishes and deliberation would pass in the situation.

    Args:
        env: The environment, just reset.
        profile: The person's profile (heart-rate parameters).
        seed: Seed of the heart's own noise (independent of the game's).
    """

    def __init__(self, env: MemoryGameAssistEnv, profile: PersonProfile, seed: int) -> None:
        self.env = env
        self.affect = _EnvAffect()
        self.affect.segment(-BASELINE_LEAD_S, env._p.stress, env._p.excitement, math.inf, 1.0, 1.0)
        self.model = HeartRateModel(profile, self.affect,  # type: ignore[arg-type]
                                    random.Random(seed), t0=-BASELINE_LEAD_S)
        self.pipeline = HeartRatePipeline(PipelineConfig())
        self.t = -BASELINE_LEAD_S
        self._grid = -BASELINE_LEAD_S
        self._rise: float | None = None
        self._pending = (0.0, 0.0, 1.0, 1.0)
        self._take(self.pipeline.start_game(round(self.t * _NS)))

    def _take(self, outputs) -> None:
        for o in outputs:
            if isinstance(o, Arousal):
                self._rise = o.delta_bpm

    def advance(self, until: float) -> None:
        """Sample the heart at every 2 Hz point up to ``until`` (seconds of game time)."""
        while self._grid <= until + 1e-9:
            bpm = self.model.sample(self._grid)
            self._take(self.pipeline.feed(round(self._grid * _NS), bpm))
            self._grid += 0.5
        self.t = max(self.t, until)

    def rise(self) -> float | None:
        """The latest heart-rate rise over baseline physio would publish (None: unknown)."""
        return self._rise

    def behaviour(self, action: int) -> None:
        """The robot starts primitive ``action`` now: the stress it relieves goes at once.

        Reads the environment's hidden person (its stress before the step, as the environment
        will relieve it), so call it just before ``env.step(action)``.
        """
        p, aff = self.env._p, self.env.um.affect
        relief = self.env.relief.get(PRIMITIVES[action].family, 0.0)
        self._pending = (p.stress * (1.0 - relief), p.excitement, aff.stress_decay, aff.excitement_decay)

    def interaction_took(self, duration: float) -> None:
        """The interaction begun by :meth:`behaviour` took ``duration`` seconds."""
        s, e, sd, ed = self._pending
        self.affect.segment(self.t, s, e, duration, sd, ed)
        self.advance(self.t + duration)


@dataclass
class PersonalisationRun:
    """The outcome for one person: preferred family after each game, and when it became theirs.

    Attributes:
        profile: The person's profile.
        preferred: The family that relieves them (the profile's hidden preference).
        choices: The family their policy prefers in the probe situation after each game.
        games_to_personalise: See :func:`personalise`.
        stressed_share: Per game, the share of interactions the person began truly stressed.
        task_return: Per game, the paper's task reward (the relief reward left out).
        undesired: Per game, the robot's undesired actions.
    """

    profile: str
    preferred: str
    choices: list[str]
    games_to_personalise: int | None
    stressed_share: list[float] = field(default_factory=list)
    task_return: list[float] = field(default_factory=list)
    undesired: list[int] = field(default_factory=list)


def preferred_family(policy: MaxQPolicy, user: str) -> str:
    """The family the person's policy chooses in the probe situation."""
    agent = policy.person_agent(user)
    return policy.explain(agent, PROBE, user)["path"][1]


def personalise(policy: MaxQPolicy, profile: str, games: int, seed: int, hold: int = 5) -> PersonalisationRun:
    """Play ``games`` games with a person of ``profile`` on-line; see the module docstring.

    ``games_to_personalise`` is the first game after which the preferred family is the
    person's own and stays so for every later game, at least ``hold`` games in all (None if it
    never settles so: a preference seen only in the last few games of the run is no evidence).
    """
    person = load_profile(profile)
    relief = dict(person.relief)
    env = MemoryGameAssistEnv(reward_mode="stage2", relief=relief)
    user = f"{profile}-{seed}"
    choices: list[str] = []
    stressed: list[float] = []
    returns: list[float] = []
    undesired: list[int] = []
    for game in range(games):
        policy.begin_game("sim", user, None)
        obs, _ = env.reset(seed=seed * 1000 + game)
        heart = SimulatedHeart(env, person, seed=7_000_003 * seed + game)
        heart.advance(0.0)
        done = False
        steps = tense = wrong = 0
        task = clock = 0.0
        while not done:
            choice = policy.choose(situation_of(obs, arousal_rise_bpm=heart.rise(), world_s=clock))
            assert choice is not None and choice.primitive is not None
            tense += env.true_user_state() == "stressed"
            steps += 1
            heart.behaviour(A[choice.primitive])
            obs, reward, terminated, truncated, info = env.step(A[choice.primitive])
            task += reward - (env.relief_reward if info["relieved"] and env.reward_mode == "stage2" else 0.0)
            wrong += info["undesired"]
            heart.interaction_took(info["duration"])
            clock += info["duration"]
            done = terminated or truncated
        policy.end_game("sim", completed=terminated)
        choices.append(preferred_family(policy, user))
        stressed.append(tense / steps)
        returns.append(task)
        undesired.append(wrong)
    want = PREFERENCES[profile]
    settled = None
    for i in range(len(choices) - hold + 1):
        if all(c == want for c in choices[i:]):
            settled = i + 1
            break
    return PersonalisationRun(profile, want, choices, settled, stressed, returns, undesired)


def new_policy(settings: LearnedPolicySettings, data_dir, seed: int) -> MaxQPolicy:
    """A loaded policy (stage 1 cached in ``data_dir``)."""
    policy = MaxQPolicy(settings, data_dir, seed)
    policy.load()
    return policy


def personalisation_figures(settings: LearnedPolicySettings, data_dir, seeds: Sequence[int], games: int,
                            tail: int = 5, hold: int = 5) -> dict[str, Any]:
    """Every profile of :data:`PREFERENCES` with each person seed, on-line and with stage 1 alone.

    Args:
        settings: The policy's settings (``stage1_file`` should be set, or stage 1 is trained).
        data_dir: Where a stage-1 policy trained here is cached.
        seeds: Person seeds (each seed's games are the same for the on-line and the stage-1 run).
        games: Games per person.
        tail: The stressed share is the mean over the last ``tail`` games.
        hold: Games the preference must hold to count as settled (see :func:`personalise`).

    Returns:
        ``games_by_person`` (per profile, :attr:`PersonalisationRun.games_to_personalise` per
        seed), ``median_games`` (per profile, the median over seeds, a run that never settled
        counting as later than any; None unless more than half settle), ``settled`` (per
        profile, seeds that settled), ``personalisation_games`` (the largest of the medians,
        None if a profile has none), ``choices`` (per profile and seed, one letter per game),
        ``stressed_share``, ``task_return`` and ``undesired`` (per profile, stage 1 alone and
        on-line, per game over the last ``tail`` games: what personalising costs the game).
    """
    by_person: dict[str, list[int | None]] = {}
    choices: dict[str, list[str]] = {}
    stressed: dict[str, dict[str, float]] = {}
    task_return: dict[str, dict[str, float]] = {}
    undesired: dict[str, dict[str, float]] = {}
    for profile in PREFERENCES:
        runs = [personalise(new_policy(settings, data_dir, seed), profile, games, seed, hold) for seed in seeds]
        frozen = settings.model_copy(update={"online": False})
        base = [personalise(new_policy(frozen, data_dir, seed), profile, games, seed, hold) for seed in seeds]
        by_person[profile] = [r.games_to_personalise for r in runs]
        choices[profile] = ["".join(c[0] for c in r.choices) for r in runs]
        stressed[profile] = {
            "stage1": round(statistics.fmean(x for r in base for x in r.stressed_share[-tail:]), 3),
            "online": round(statistics.fmean(x for r in runs for x in r.stressed_share[-tail:]), 3),
        }
        task_return[profile] = {name: round(statistics.fmean(x for r in rs for x in r.task_return[-tail:]), 1)
                                for name, rs in (("stage1", base), ("online", runs))}
        undesired[profile] = {name: round(statistics.fmean(x for r in rs for x in r.undesired[-tail:]), 2)
                              for name, rs in (("stage1", base), ("online", runs))}
    medians: dict[str, float | None] = {}
    for profile, games_needed in by_person.items():
        known = sorted(g for g in games_needed if g is not None)
        # a never-settled run counts as later than any settled one
        medians[profile] = (statistics.median(known + [games + 1] * (len(games_needed) - len(known)))
                            if 2 * len(known) > len(games_needed) else None)
    overall = None if any(m is None for m in medians.values()) else max(medians.values())
    return {"personalisation_games": overall, "median_games": medians, "games_by_person": by_person,
            "settled": {p: f"{sum(g is not None for g in v)}/{len(v)}" for p, v in by_person.items()},
            "choices": choices, "stressed_share": stressed, "task_return": task_return, "undesired": undesired,
            "games": games, "seeds": list(seeds)}
