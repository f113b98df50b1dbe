"""The memory-game assistive task as a Gymnasium environment (paper §6).

One step is one *interaction*: the robot performs a primitive action, then the simulated
person responds (bi-gram user model) and the robot observes the result through its error
models (speech recognition per game, card identity per cell, face-up count, user state).

Stage-1 rewards are the paper's: -1 per primitive, -20 more for an undesired one, +21 when
the person asked a help question and the robot chose the Help family. Stage 2 (``reward_mode
= "stage2"``) adds ``relief_reward`` when the robot's action brings the person from stressed to
not stressed, the signal of the on-line, per-person training.

Observation: see :mod:`services.deliberation.task.spaces`.
"""

from __future__ import annotations

import random
from dataclasses import dataclass, field
from typing import Any

import gymnasium as gym
import numpy as np

from services.deliberation.task.models import ErrorModels, UserModel, load_error_models, load_user_model
from services.deliberation.task.spaces import (
    ANSWERS,
    A,
    H,
    HUMAN_ACTS,
    OBS_NVEC,
    PRIMITIVES,
    QUESTIONS,
    START,
    U,
    USER_STATES,
)

N_PAIRS = 8
ROBOT_S = {"celebrate": 3.0, "encourage": 3.0, "instruct": 3.5, "help": 3.0}
PERSON_S = {"flip": 4.0, "flip_back": 2.0, "remove": 2.0, "idle": 25.0}
QUESTION_S = 3.0


@dataclass
class _Person:
    """The hidden state of the simulated game and person."""

    pairs: int = 0
    face_up: int = 0
    match: bool = False
    seen: int = 0
    question: str | None = None
    answer_known: bool = False
    last_act: str = "none"
    after_help: bool = False
    stress: float = 0.0
    excitement: float = 0.0
    last_round_matched: bool | None = None
    rate: float = 0.82
    identity_cells: list[float] = field(default_factory=list)


class MemoryGameAssistEnv(gym.Env):
    """The robot assisting one simulated person through one memory game.

    Args:
        user_model: The bi-gram user model (default: the shipped estimates).
        error_models: Speech, vision and user-state error models (default: the shipped ones).
        reward_mode: ``stage1`` (the paper's rewards) or ``stage2`` (plus relief rewards).
        relief: The person's hidden preference: share of stress each behaviour family
            relieves (default: the user model's).
        relief_reward: Stage-2 reward for bringing the person out of stress.
    """

    metadata = {"render_modes": []}

    def __init__(self, user_model: UserModel | None = None, error_models: ErrorModels | None = None,
                 reward_mode: str = "stage1", relief: dict[str, float] | None = None,
                 relief_reward: float = 10.0) -> None:
        if reward_mode not in ("stage1", "stage2"):
            raise ValueError(f"reward_mode is stage1 or stage2, not {reward_mode!r}")
        self.um = user_model or load_user_model()
        self.em = error_models or load_error_models()
        self.reward_mode = reward_mode
        self.relief = dict(self.um.affect.relief if relief is None else relief)
        self.relief_reward = relief_reward
        self.observation_space = gym.spaces.MultiDiscrete(np.array(OBS_NVEC, dtype=np.int64))
        self.action_space = gym.spaces.Discrete(len(PRIMITIVES))
        self._rng = random.Random()
        self._p = _Person()
        self._last_robot = START
        self._last_kind = "start"
        self._obs_act = "none"
        self._obs_state = U["neutral"]
        self._steps = 0
        self._rows = {k: self._row(k) for k in self.um.bigram}
        self._totals = {k: sum(w for _, w in row) for k, row in self._rows.items()}
        self.stats: dict[str, int] = {}

    def _row(self, kind: str) -> list[tuple[str, float]]:
        row = self.um.bigram[kind]
        return [(a, row[a]) for a in self.um.actions]

    # -- gymnasium API -------------------------------------------------------------------------
    def reset(self, *, seed: int | None = None, options: dict[str, Any] | None = None):
        """Start a new game with a new speaker; ``options["relief"]`` sets the person's preference."""
        super().reset(seed=seed)
        if seed is not None:
            self._rng.seed(seed)
        elif not hasattr(self, "_seeded"):
            self._rng.seed(int(self.np_random.integers(2**31)))
        self._seeded = True
        if options and "relief" in options:
            self.relief = dict(options["relief"])
        sr = self.em.speech.recognition_rate
        self._p = _Person(rate=min(0.99, max(0.05, self._rng.gauss(sr["mean"], sr["sd"]))),
                          identity_cells=[x for row in self.em.vision.identity_rate for x in row])
        self._last_robot, self._last_kind = START, "start"
        self._obs_act, self._obs_state, self._steps = "none", U["neutral"], 0
        self.stats = {"undesired": 0, "helps": 0, "questions": 0, "relieved": 0, "steps": 0}
        return self._observe(), {"true_state": self.true_user_state()}

    def step(self, action: int):
        """The robot performs primitive ``action``; the person responds."""
        if not self.action_space.contains(action):
            raise ValueError(f"action {action!r} is not one of the {len(PRIMITIVES)} primitives")
        p = self._p
        prim = PRIMITIVES[int(action)]
        was_stressed = self.true_user_state() == "stressed"
        desired = self.desired()
        reward = -1.0
        undesired = prim.name not in desired
        kind = prim.kind
        if p.question is not None and prim.family == "help":
            reward += 21.0
        if prim.family == "help" and p.question is not None:
            answer = ANSWERS[p.question][p.answer_known]
            if prim.name != answer:
                kind = "help_wrong"
            elif prim.name.endswith("_unknown"):
                kind, p.question = "help_unknown", None
            elif self._rng.random() < self._identity_rate():
                p.question, p.after_help = None, prim.name in ("help_localise_known", "help_hint", "help_recall_known")
                self.stats["helps"] += 1
            else:
                kind, undesired = "help_wrong", True  # the card was misidentified: wrong help
        if undesired:
            reward -= 20.0
            self.stats["undesired"] += 1
        p.stress *= 1.0 - self.relief.get(prim.family, 0.0)
        self._last_robot, self._last_kind = int(action), kind
        act = self._respond(kind)
        duration = ROBOT_S[prim.family] + (QUESTION_S if act.startswith("ask") else PERSON_S.get(act, 3.0))
        relieved = was_stressed and self.true_user_state() != "stressed"
        if relieved:
            self.stats["relieved"] += 1
            if self.reward_mode == "stage2":
                reward += self.relief_reward
        self._steps += 1
        self.stats["steps"] = self._steps
        terminated = p.pairs >= N_PAIRS
        truncated = not terminated and self._steps >= self.um.max_steps
        info = {"duration": duration, "undesired": undesired, "true_state": self.true_user_state(),
                "relieved": relieved, "person_act": act, "kind": kind}
        return self._observe(), reward, terminated, truncated, info

    # -- the person ----------------------------------------------------------------------------
    def desired(self) -> frozenset[str]:
        """The primitives appropriate to the true situation (the others cost 20 more)."""
        p = self._p
        if p.question is not None:
            answer = ANSWERS[p.question][p.answer_known]
            # after a wrong answer the robot may not repeat itself: a hint is fine too
            return frozenset({answer, "help_hint"} if self._last_robot == A[answer] else {answer})
        if p.face_up == 2 and p.match:
            out = {"instruct_remove_pair"} | ({"celebrate_match"} if self._last_kind != "celebrate" else set())
        elif p.face_up == 2:
            out = {"encourage_miss", "instruct_flip_back", "help_hint"}
        elif p.face_up == 1:
            out = {"instruct_flip_second", "encourage_keep_going"}
        else:
            out = {"instruct_flip_cards", "encourage_keep_going"}
        if p.last_act == "idle":
            out.add("instruct_reengage")
        return frozenset(out)

    def _board_move(self) -> str:
        p = self._p
        if p.face_up < 2:
            return "flip"
        return "remove" if p.match else "flip_back"

    def _respond(self, kind: str) -> str:
        p = self._p
        repeat = p.question is not None and self._rng.random() < self.um.repeat_question
        if repeat:
            act = p.question
        else:
            p.question = None
            x = self._rng.random() * self._totals[kind]
            act = "idle"
            for a, w in self._rows[kind]:
                x -= w
                if x < 0:
                    act = a
                    break
            if act == "move":
                act = self._board_move()
            elif (act == "ask_identify" and p.face_up == 0) or (act == "ask_localise" and p.face_up == 2):
                act = "ask_help"
        self._apply(act, repeat=repeat)
        return act

    def _apply(self, act: str, repeat: bool = False) -> None:
        p, um, rng = self._p, self.um, self._rng
        aff = um.affect
        p.stress *= aff.stress_decay
        p.excitement *= aff.excitement_decay
        if act == "flip":
            n = 2 if p.face_up == 0 and rng.random() < 0.85 else 1
            if p.face_up == 0 and n == 1:
                p.face_up = 1
            else:
                p.face_up = 2
                chance = um.match.after_help if p.after_help else min(
                    um.match.cap, um.match.base + um.match.per_pair * p.pairs)
                p.match = rng.random() < chance
                p.last_round_matched = p.match
                if p.match:
                    p.excitement += aff.excitement_on_match * (1 - p.excitement)
                else:
                    p.stress += aff.stress_on_mismatch * (1 - p.stress)
            remaining = 2 * (N_PAIRS - p.pairs)
            for _ in range(n):
                if rng.random() >= p.seen / max(1, remaining):
                    p.seen = min(remaining, p.seen + 1)
            p.after_help = False
        elif act == "flip_back":
            p.face_up, p.match = 0, False
        elif act == "remove":
            p.pairs += 1
            p.face_up, p.match = 0, False
            p.seen = max(0, p.seen - 2)
        elif act in QUESTIONS:
            self.stats["questions"] += 1
            p.question = act
            remaining = max(1, 2 * (N_PAIRS - p.pairs))
            if repeat:
                pass  # the same question again: what the robot remembers of that card is unchanged
            elif act in ("ask_recall", "ask_localise"):
                p.answer_known = rng.random() < min(1.0, um.seen_factor * p.seen / remaining)
            else:
                p.answer_known = True
        p.last_act = act
        # what the robot hears: a question may be misrecognised as another one
        if act in QUESTIONS and rng.random() >= p.rate:
            self._obs_act = rng.choice([q for q in QUESTIONS if q != act])
        else:
            self._obs_act = act
        truth = U[self.true_user_state()]
        if rng.random() < self.em.user_state.accuracy:
            self._obs_state = truth
        else:
            self._obs_state = rng.choice([u for u in range(len(USER_STATES)) if u != truth])

    def _identity_rate(self) -> float:
        return self._rng.choice(self._p.identity_cells)

    def true_user_state(self) -> str:
        """The person's true user state (paper Table 1)."""
        p, aff = self._p, self.um.affect
        high = p.stress > aff.high_stress or p.excitement > aff.high_excitement
        matched = bool(p.last_round_matched)
        if high:
            return "excited" if matched else "stressed"
        return "pleased" if matched else "neutral"

    def _observe(self) -> np.ndarray:
        p, em, rng = self._p, self.em, self._rng
        up = p.face_up
        if rng.random() >= em.vision.count_rate[up]:
            # a miscount is one of the two other counts (clipping up +/- 1 would turn half the
            # errors at 0 and 2 cards into right answers, and detect those counts too often)
            up = rng.choice([n for n in (0, 1, 2) if n != up])
        match = int(up == 2 and p.face_up == 2 and p.match)
        known = int(p.answer_known if p.question is not None else 0)
        return np.array([self._last_robot, H[self._obs_act], up, match, known, self._obs_state], dtype=np.int64)


def observed_question(obs) -> str | None:
    """The question the robot heard in ``obs`` (or None)."""
    act = HUMAN_ACTS[int(obs[1])]
    return act if act in QUESTIONS else None
