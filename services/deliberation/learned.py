"""The learned policy live: the stage-1 MAXQ policy, and each person's own on-line values (stage 2).

Stage 1 is trained off-line on the simulated user (``brian train``, or here on first use,
seeded, and cached in the data directory). Stage 2 runs in the game: the person's values start
as a copy of stage 1 (only the entries they change are stored), the robot explores only while
the person is stressed, and a behaviour answering a stressed person is rewarded by how much it
relieved them: by default the share of their heart-rate rise over baseline it took away
(``relief_signal: graded``), or, as in the paper, whether it brought them from stressed to not
stressed (``binary``). A person's values have two parts (:class:`PersonAgent`): their task values (the
MAXQ tables), which go on learning from the game as it is played, at stage 1's learning rate;
and their relief values, one per behaviour family, learned from their stressed interactions
only and added to the Root's choice while they read stressed. Live, nobody says which action was
undesired, so the reward the task values learn from is the stage-1 model's own estimate
``V(primitive, s)`` (-1 when desired, about -21 when not). This policy does no I/O: the updates
of each step are handed to the caller, which commits them before it acts.
"""

from __future__ import annotations

import hashlib
import json
import logging
import sys
from collections import OrderedDict
from dataclasses import dataclass
from pathlib import Path
from typing import Any, Literal

from pydantic import Field

from common.config import Section
from services.deliberation.maxq import MaxQAgent, MaxQHParams, Schedule, load_maxq, save_agent
from services.deliberation.maxq.maxq import MaxQController, MaxQTables
from services.deliberation.maxq.persistence import PersistenceError, decode_key, encode_key
from services.deliberation.policy import UNTIMED_INTERACTION_S, Choice, Situation
from services.deliberation.task.env import MemoryGameAssistEnv
from services.deliberation.task.graph import memory_game_graph
from services.deliberation.task.models import ERROR_MODELS_FILE, USER_MODEL_FILE
from services.deliberation.task.spaces import (
    HUMAN_ACTS,
    OBS_FIELDS,
    PRIMITIVES,
    START,
    USER_STATE,
    USER_STATES,
    A,
    H,
    U,
)
from services.deliberation.training import (
    MAXQ_STAGE1,
    MAXQ_STAGE1_EPISODES,
    REFRESH_EPISODES,
    REFRESH_EPSILON,
    LearnerSettings,
    refresh_root_values,
)

log = logging.getLogger(__name__)
_TABLES = {"v": "v", "c": "c", "ci": "c_inside"}


class LearnedPolicySettings(Section):
    """The MAXQ policy's settings.

    The stage-1 defaults are :data:`~services.deliberation.training.MAXQ_STAGE1` and
    :data:`~services.deliberation.training.MAXQ_STAGE1_EPISODES` (chosen by the learning
    benchmark's sweep), so that ``brian train`` and a policy trained here on first use agree.

    Attributes:
        stage1_file: The stage-1 policy (default: ``<data_dir>/policies/stage1-<graph hash>-<training
            hash>.json.gz``, trained on first use when absent).
        stage1_episodes: Training episodes when stage 1 must be trained here.
        stage1_alpha: Stage-1 learning rate.
        stage1_epsilon_decay: Stage-1 per-episode epsilon decay (levels 0-2; level 3 greedy).
        stage1_initial_value: Stage-1 value of a table entry never updated.
        stage1_epsilon_floor: Stage-1 exploration floor (``LearnerSettings.epsilon_floor``).
        stage1_alpha_decay: Stage-1 per-episode factor of the annealed learning rate (1: constant).
        stage1_alpha_floor: Stage-1 learning rate the annealed one approaches.
        stage1_gamma: Stage-1 discount per second of interaction (``LearnerSettings.gamma``);
            a person's values (stage 2) are learned with the discount of the stage-1 policy
            they start from.
        online: Learn on-line, per person (stage 2).
        explore_epsilon: Exploration while the person is stressed (else greedy), at the levels
            ``explore_levels`` names.
        explore_levels: How many levels from the Root explore: 1 (the default), the Root only,
            which behaviour family to try; 3, also which behaviour and which line, as stage 1
            explores. Relief is learned per family, and a random line within a family is often
            wrong for the situation: exploring three levels tripled the undesired actions of a
            person's games (about 5.5 a game against 2.3 for stage 1 alone), the Root alone
            added about 1 (``docs/deliberation.md``), with people personalised as fast.
        explore_margin: Exploring at the Root tries only the families whose choice value is
            within this of the best (None: every applicable family). 10 is half of what an
            undesired line costs: a family the robot's own values put that far below the others
            is one they predict to be wrong here, and not worth trying on a stressed person.
            With it a person's games had as many undesired actions as stage 1's alone, against
            about one more a game without it, and people were personalised as fast
            (``docs/deliberation.md``).
        alpha: Stage-2 learning rate of the person's task values (the MAXQ tables); the task
            values are as noisy on-line as off-line, so by default stage 1's.
        relief_prior_weight: How many of the person's own outcomes the prior of a relief value
            (the full relief reward) counts as.
        relief_reward: Reward for a full relief outcome (see ``relief_signal``); also every
            family's relief value before the person has shown otherwise. 20: with the graded
            signal a relieving family's outcomes average about 0.7 and the others' 0.3-0.45,
            and the difference must outweigh stage 1's task-value differences at a stressed
            mismatch (about 1) and their on-line drift (1-3); at 10 the help- and instruction-
            relieved people settled for 8 and 6 of 10 (``docs/deliberation.md``).
        relief_signal: What a stressed interaction's relief outcome is. ``binary`` (the paper):
            1 when the person's state reads stressed before the behaviour and not stressed at the
            next interaction, else 0. ``graded`` (the default): how much of their heart-rate rise
            over baseline the behaviour took away, from the rise when it was chosen
            (:attr:`Situation.arousal_rise_bpm`) to the rise at the next interaction,
            ``clip((ref - end) / ref, 0, 1)`` with ``ref`` the larger of the rise at the start and
            ``relief_reference_bpm``: the heart lags the stress (and physio's reading lags the
            heart), so when the robot answers a mismatch its stress has not reached the heart
            rate yet, and a person read as stressed is taken to be at least at the arousal
            threshold. The outcome is times ``relief_reward``. Without both readings (no sensor,
            no baseline yet) the graded signal falls back to the binary one for that
            interaction.
        relief_reference_bpm: The least rise a stressed reading is taken to stand for (physio's
            arousal threshold, the paper's 5 bpm).
        cache_users: People whose values are kept in memory.
    """

    stage1_file: Path | None = None
    stage1_episodes: int = Field(default=MAXQ_STAGE1_EPISODES, ge=1)
    stage1_alpha: float = Field(default=MAXQ_STAGE1.alpha, gt=0, le=1)
    stage1_epsilon_decay: float = Field(default=MAXQ_STAGE1.epsilon_decay, gt=0, le=1)
    stage1_initial_value: float = MAXQ_STAGE1.initial_value
    stage1_epsilon_floor: float = Field(default=MAXQ_STAGE1.epsilon_floor, ge=0, lt=1)
    stage1_alpha_decay: float = Field(default=MAXQ_STAGE1.alpha_decay, gt=0, le=1)
    stage1_alpha_floor: float = Field(default=MAXQ_STAGE1.alpha_floor, ge=0, le=1)
    stage1_gamma: float = Field(default=MAXQ_STAGE1.gamma, gt=0, le=1)
    online: bool = True
    explore_epsilon: float = Field(default=0.3, ge=0, le=1)
    explore_levels: int = Field(default=1, ge=1, le=3)
    explore_margin: float | None = Field(default=10.0, ge=0)
    alpha: float = Field(default=MAXQ_STAGE1.alpha, gt=0, le=1)
    relief_prior_weight: float = Field(default=1.0, gt=0)
    relief_reward: float = Field(default=20.0, ge=0)
    relief_signal: Literal["binary", "graded"] = "graded"
    relief_reference_bpm: float = Field(default=5.0, gt=0)
    cache_users: int = Field(default=64, ge=1)

    def stage1_learner(self) -> LearnerSettings:
        """The stage-1 hyper-parameters as the training module's :class:`LearnerSettings`."""
        return LearnerSettings(alpha=self.stage1_alpha, epsilon_decay=self.stage1_epsilon_decay,
                               initial_value=self.stage1_initial_value, epsilon_floor=self.stage1_epsilon_floor,
                               alpha_decay=self.stage1_alpha_decay, alpha_floor=self.stage1_alpha_floor,
                               gamma=self.stage1_gamma)


def stage1_hparams(settings: LearnedPolicySettings) -> MaxQHParams:
    """Hyper-parameters of the off-line stage (the paper: epsilon from 1 at levels 0-2, level 3 greedy)."""
    return settings.stage1_learner().maxq_hparams()


def stage2_hparams(settings: LearnedPolicySettings, initial_value: float | None = None,
                   gamma: float | None = None) -> MaxQHParams:
    """Hyper-parameters of the on-line stage: constant exploration, applied only when stressed.

    Args:
        settings: The policy's settings.
        initial_value: The stage-1 policy's value of an entry never updated (default: the
            configured stage-1 one); a person's values must read the same as stage 1's until
            they change, or their first game would not start from stage 1's policy.
        gamma: The stage-1 policy's discount (default: the configured stage-1 one): a person's
            values go on from stage 1's, so they are learned with the same discount.
    """
    eps, greedy = Schedule.constant(settings.explore_epsilon), Schedule.constant(0.0)
    levels = (eps,) * settings.explore_levels + (greedy,) * (4 - settings.explore_levels)
    init = settings.stage1_initial_value if initial_value is None else initial_value
    return MaxQHParams(alpha=Schedule.constant(settings.alpha), epsilon_by_level=levels,
                       initial_value=init, gamma=settings.stage1_gamma if gamma is None else gamma)


def train_stage1(settings: LearnedPolicySettings, seed: int, episodes: int | None = None,
                 refresh_episodes: int = REFRESH_EPISODES) -> MaxQAgent:
    """Train a stage-1 agent on the simulated user (seeded, reproducible).

    The games are those of :func:`services.deliberation.training.learning_curve` for the same
    seed (the environment is seeded once, at the first game), so with the default settings this
    is the seed's MAXQ agent of the learning benchmark (2,000 games) and of ``brian train
    --episodes 2000``; like ``brian train``'s, it ends with ``refresh_episodes`` games of
    :func:`~services.deliberation.training.refresh_root_values` (none by default).
    """
    agent = MaxQAgent(memory_game_graph(), stage1_hparams(settings), seed=seed)
    env = MemoryGameAssistEnv()
    for episode in range(episodes or settings.stage1_episodes):
        agent.train_episode(env, seed=seed if episode == 0 else None)
    return refresh_root_values(agent, seed, episodes=refresh_episodes)


TASK_SOURCES = (*sorted(Path(sys.modules[MemoryGameAssistEnv.__module__].__file__ or "").parent.glob("*.py")),
                Path(sys.modules[refresh_root_values.__module__].__file__ or ""))
"""The simulator's and the training code's source files (``services/deliberation/task/*.py``,
``training.py``: dynamics, rewards, the refresh and its seeds), part of the stage-1 cache key: a
policy trained by other code is not reused (a changed comment retrains too)."""


def stage1_training_key(settings: LearnedPolicySettings, seed: int) -> str:
    """A short hash of everything a stage-1 policy trained here depends on.

    The task graph, the stage-1 hyper-parameters, the budget, the seed, the user and error
    models it is trained against and the simulator's code (:data:`TASK_SOURCES`: its rewards,
    durations and dynamics): a cached policy is reused only if all of them are unchanged.
    """
    h = hashlib.sha256()
    h.update(memory_game_graph().graph_hash().encode())
    h.update(json.dumps([stage1_hparams(settings).to_dict(), settings.stage1_episodes, seed,
                         REFRESH_EPISODES, REFRESH_EPSILON], sort_keys=True).encode())
    for f in (USER_MODEL_FILE, ERROR_MODELS_FILE, *TASK_SOURCES):
        h.update(f.read_bytes())
    return h.hexdigest()[:12]


def stage1_cache_path(settings: LearnedPolicySettings, data_dir: Path, seed: int) -> Path:
    """Where a stage-1 policy trained here is cached (keyed by :func:`stage1_training_key`)."""
    graph = memory_game_graph()
    return data_dir / "policies" / f"stage1-{graph.graph_hash()[:12]}-{stage1_training_key(settings, seed)}.json.gz"


def ensure_stage1(settings: LearnedPolicySettings, data_dir: Path, seed: int) -> tuple[MaxQAgent, Path]:
    """Load the stage-1 policy, training and caching it first if there is none."""
    graph = memory_game_graph()
    path = settings.stage1_file or stage1_cache_path(settings, data_dir, seed)
    if path.exists():
        try:
            return load_maxq(path, graph), path
        except PersistenceError as exc:
            if settings.stage1_file is not None:
                raise
            log.warning("cached stage-1 policy %s is unusable (%s); training a new one", path, exc)
    log.info("no stage-1 policy at %s: training one (%d episodes, seed %d)", path, settings.stage1_episodes, seed)
    agent = train_stage1(settings, seed)
    path.parent.mkdir(parents=True, exist_ok=True)
    save_agent(agent, path)
    return agent, path


_ABSENT = object()


class RecordingDict(dict):
    """A dict that remembers which keys were written since :meth:`take`, and what they held
    before the last :meth:`settle`, so that a change the store refused can be undone."""

    def __init__(self, *args: Any) -> None:
        super().__init__(*args)
        self.dirty: set[Any] = set()
        self.prior: dict[Any, Any] = {}

    def __setitem__(self, key: Any, value: Any) -> None:
        if key not in self.prior:
            self.prior[key] = dict.get(self, key, _ABSENT)
        super().__setitem__(key, value)
        self.dirty.add(key)

    def take(self) -> set[Any]:
        """The keys written since the last call."""
        out, self.dirty = self.dirty, set()
        return out

    def settle(self) -> None:
        """What is held now is kept (it is stored): forget the earlier values."""
        self.prior.clear()

    def rollback(self) -> None:
        """Put back every value written since :meth:`settle` (the store did not take them)."""
        for key, value in self.prior.items():
            if value is _ABSENT:
                dict.pop(self, key, None)
            else:
                dict.__setitem__(self, key, value)
        self.prior.clear()
        self.dirty.clear()


RELIEF_TABLE = "r"
"""Store table of a person's relief values (node ``Root``, key ``[]``, child the family)."""
RELIEF_COUNT_TABLE = "rn"
"""Store table of the number of outcomes behind each relief value (same keys)."""
_NO_KEY = ()


class PersonAgent(MaxQAgent):
    """One person's agent: their task values (MAXQ tables, from stage 1) and their relief values.

    The relief value of a behaviour family is the relief reward the person is expected to
    give when the robot plays that family while they read stressed: the paper's stage-2 reward
    ("a successful action improves the user state from stressed to not stressed"), or its
    graded form (the share of the heart-rate rise taken away), learned per family as the paper
    plots it per sub-task. It is added to the Root's completion when
    the Root *chooses* a family in a stressed state, as MAXQ adds a pseudo-reward to the
    inside completion ``C~``: it steers the choice but is not reported upwards or fed back
    into the task values. It is kept out of the task values because the return is undiscounted
    and stress also subsides by itself: nearly every stressed spell ends in a relief reward
    sooner or later whatever the robot does, so as a reward in the return it adds an amount
    that hardly depends on the choice (about 10 per spell, 70-90 per game) to every value,
    and in a handful of games its noise drowns the difference a family makes now.

    Args:
        graph: The task graph.
        hparams: Stage-2 hyper-parameters.
        seed: Seed of exploration.
        relief_prior: Every family's relief value before the person's own outcomes (optimistic:
            the full relief reward, so the families are tried in the stage-1 order until one
            proves itself).
        relief: Stored relief values by family.
        relief_n: Stored counts of the outcomes behind them.
        explore_margin: When exploring at the Root, try only the families whose choice value
            (``V + C~`` with the relief value) is within this of the best; None: every
            applicable family.
    """

    def __init__(self, graph, hparams: MaxQHParams, seed: int, relief_prior: float,
                 relief: dict[str, float] | None = None, relief_n: dict[str, float] | None = None,
                 explore_margin: float | None = None) -> None:
        super().__init__(graph, hparams, seed=seed)
        self.relief_prior = relief_prior
        self.explore_margin = explore_margin
        self.relief = RecordingDict()
        self.relief_n = RecordingDict()
        for family, value in (relief or {}).items():
            dict.__setitem__(self.relief, family, value)
        for family, n in (relief_n or {}).items():
            dict.__setitem__(self.relief_n, family, n)
        self._family_of = {prim: family for family in graph.tasks[graph.root].children
                           for prim in _primitives_under(graph, family)}

    def exploration_children(self, task: str, state: Any, children: list[str]) -> list[str]:
        """At the Root, the families within ``explore_margin`` of the best choice value (see
        :class:`LearnedPolicySettings`); everywhere else, and without a margin, every child."""
        if self.explore_margin is None or task != self.graph.root:
            return children
        values = [self.q(task, state, c, inside=True) for c in children]
        best = max(values)
        return [c for c, v in zip(children, values) if v >= best - self.explore_margin]

    def family_of(self, primitive: str) -> str:
        """The behaviour family (Root child) a primitive belongs to."""
        return self._family_of[primitive]

    def relief_value(self, family: str) -> float:
        """The person's relief value of ``family``."""
        return self.relief.get(family, self.relief_prior)

    def relief_count(self, family: str) -> float:
        """How many of the person's stressed interactions ``family`` has answered."""
        return self.relief_n.get(family, 0.0)

    def learn_relief(self, family: str, relieved: bool | float, reward: float, prior_weight: float) -> None:
        """One stressed interaction answered with ``family``: how far did it relieve the person?

        ``relieved`` is the outcome in [0, 1]: True / False for the binary signal (out of stress
        or not), the share of the arousal taken away for the graded one; the interaction earns
        ``reward`` times it. The relief value is the mean of the person's outcomes with the
        prior counted as ``prior_weight`` outcomes: whether a behaviour relieves a person is
        taken to be stable over a few games, and one outcome in two can be a misreading of the
        person's state, so every outcome counts alike rather than the latest most.
        """
        n = self.relief_count(family)
        old = self.relief_value(family)
        self.relief[family] = old + (reward * float(relieved) - old) / (n + prior_weight + 1.0)
        self.relief_n[family] = n + 1.0

    @property
    def choice_bonus_tasks(self) -> frozenset[str]:
        """The Root: the relief values steer the choice of a behaviour family."""
        return frozenset({self.graph.root})

    def choice_bonus(self, task: str, state: Any, child: str) -> float:
        """The person's relief value of the family ``child`` while they read stressed, else 0.

        Added to the Root's ``V + C~`` only (see :meth:`MaxQAgent.choice_bonus`): it steers which
        family is chosen, and is never stored in or learned into the task values.
        """
        return self.relief_value(child) if int(state[USER_STATE]) == U["stressed"] else 0.0


def _took(start_s: float | None, end_s: float | None) -> float:
    """An interaction's SMDP duration: the world seconds between its choice and the next."""
    if start_s is None or end_s is None:
        return UNTIMED_INTERACTION_S
    return max(0.0, end_s - start_s)


def _primitives_under(graph, name: str) -> list[str]:
    if name in graph.primitives:
        return [name]
    return [p for child in graph.tasks[name].children for p in _primitives_under(graph, child)]


@dataclass(frozen=True)
class Update:
    """One learned value to store: table (v, c, ci; r, rn for relief values and their counts),
    node, abstracted-state key (JSON), child."""

    table: str
    node: str
    key: str
    child: str
    value: float


def _key_text(key: Any) -> str:
    return json.dumps(encode_key(key), separators=(",", ":"))


@dataclass
class _Person:
    user_id: str
    agent: PersonAgent
    controller: MaxQController | None = None
    last_obs: Any = None
    last_primitive: str | None = None
    was_stressed: bool = False
    start_rise: float | None = None
    learn: bool = True  # False: their stored values are another graph's, so nothing is learned
    last_world_s: float | None = None  # when the last behaviour was chosen (world seconds)
    undo: tuple | None = None  # the above as the change being committed found them

    def tables(self) -> tuple[RecordingDict, ...]:
        t = self.agent.tables
        return tuple(x for x in (t.v, t.c, t.c_inside, self.agent.relief, self.agent.relief_n)
                     if isinstance(x, RecordingDict))

    def begin_change(self) -> None:
        """What is held now is stored; keep it to go back to if the coming change is not."""
        for table in self.tables():
            table.settle()
        self.undo = (self.controller.copy() if self.controller is not None else None, self.last_obs,
                     self.last_primitive, self.was_stressed, self.start_rise, self.last_world_s)

    def rollback(self) -> None:
        """Back to what :meth:`begin_change` found: the change was never stored nor acted on."""
        for table in self.tables():
            table.rollback()
        if self.undo is not None:
            (self.controller, self.last_obs, self.last_primitive, self.was_stressed, self.start_rise,
             self.last_world_s) = self.undo
            self.undo = None


class MaxQPolicy:
    """The MAXQ policy, one value overlay per person, driven one interaction at a time."""

    name = "maxq"

    def __init__(self, settings: LearnedPolicySettings, data_dir: Path, seed: int) -> None:
        """Args:
        settings: The policy's settings.
        data_dir: Where the stage-1 policy is cached.
        seed: Seed of stage-1 training and of exploration.
        """
        self.settings = settings
        self.data_dir = data_dir
        self.seed = seed
        self.graph = memory_game_graph()
        self.stage1: MaxQAgent | None = None
        self.stage1_path: Path | None = None
        self._active: dict[str, _Person] = {}
        self._ending: dict[str, _Person] = {}  # a game's end not yet stored (rollback() takes it back)
        self._cache: OrderedDict[str, PersonAgent] = OrderedDict()
        self._versions: dict[str | None, int] = {}
        self._explained: OrderedDict[tuple, dict[str, Any]] = OrderedDict()
        self._memos: OrderedDict[tuple, dict] = OrderedDict()

    def load(self) -> None:
        """Load (or train and cache) the stage-1 policy."""
        self.stage1, self.stage1_path = ensure_stage1(self.settings, self.data_dir, self.seed)

    @property
    def graph_hash(self) -> str:
        """The task graph's hash, stored with every person's values."""
        return self.graph.graph_hash()

    # -- people ------------------------------------------------------------------------------
    def person_agent(self, user_id: str | None, entries: list | None = None) -> PersonAgent:
        """The agent holding ``user_id``'s values: stage 1 overlaid with their stored entries."""
        assert self.stage1 is not None, "load() the policy first"
        if user_id is not None and user_id in self._cache and entries is None:
            self._cache.move_to_end(user_id)
            return self._cache[user_id]
        base = self.stage1.tables
        tables = MaxQTables(RecordingDict(base.v), RecordingDict(base.c), RecordingDict(base.c_inside))
        relief: dict[str, float] = {}
        relief_n: dict[str, float] = {}
        for e in entries or []:
            key = decode_key(json.loads(e.key))
            if e.table == RELIEF_TABLE:
                relief[e.child] = e.value
            elif e.table == RELIEF_COUNT_TABLE:
                relief_n[e.child] = e.value
            elif e.table == "v":
                dict.__setitem__(tables.v, (e.node, key), e.value)
            else:
                target = tables.c if e.table == "c" else tables.c_inside
                dict.__setitem__(target, (e.node, key, e.child), e.value)
        agent = PersonAgent(self.graph, stage2_hparams(self.settings, self.stage1.hparams.initial_value,
                                                         self.stage1.hparams.gamma),
                            seed=self.seed, relief_prior=self.settings.relief_reward, relief=relief,
                            relief_n=relief_n, explore_margin=self.settings.explore_margin)
        agent.restore(tables, self.stage1.episodes_trained, dict(self.stage1.visits))
        if user_id is not None:
            self._cache[user_id] = agent
            while len(self._cache) > self.settings.cache_users:
                self._cache.popitem(last=False)
        return agent

    def forget(self, user_id: str) -> None:
        """Drop a person's in-memory values (after a reset or delete)."""
        self._cache.pop(user_id, None)
        self._bump(user_id)

    def _bump(self, user_id: str | None) -> None:
        """A new version of the person's values: the answers and memos of the old one are dropped."""
        self._versions[user_id] = self._versions.get(user_id, 0) + 1

    def cached_agent(self, user_id: str) -> PersonAgent | None:
        """The person's agent if it is in memory (it is always current: this process is the only writer).

        The agent of a game in progress comes first: the cache may have evicted it meanwhile,
        and a copy loaded from the store would not follow the game's learning.
        """
        for person in self._active.values():
            if person.user_id == user_id:
                return person.agent if person.learn else None
        agent = self._cache.get(user_id)
        if agent is not None:
            self._cache.move_to_end(user_id)
        return agent

    # -- games -------------------------------------------------------------------------------
    def begin_game(self, robot: str, user_id: str, entries: list | None, *, last_primitive: str | None = None,
                   learn: bool = True) -> None:
        """A game starts (or resumes) on ``robot`` with ``user_id``.

        Args:
            robot: The robot.
            user_id: The person.
            entries: Their stored values (None: none).
            last_primitive: The robot's last line in a resumed game (what the next choice sees).
            learn: False to play stage 1's values and learn nothing (the person's stored values
                belong to another task graph: they are neither used nor overwritten).
        """
        self._ending.pop(robot, None)
        if learn:
            agent = self.person_agent(user_id, entries if user_id not in self._cache else None)
        else:
            self.forget(user_id)
            agent = self.person_agent(None)
        self._active[robot] = _Person(user_id, agent, last_primitive=last_primitive
                                      if last_primitive in self.graph.primitives else None, learn=learn)

    def abandon(self, robot: str) -> None:
        """The game on ``robot`` never began after all (its start could not be stored)."""
        self._active.pop(robot, None)
        self._ending.pop(robot, None)

    def rollback(self, robot: str) -> None:
        """The store refused what the last :meth:`choose` or :meth:`end_game` on ``robot``
        changed: put the person back as the store has them (and a refused end back in play)."""
        person = self._ending.pop(robot, None) or self._active.get(robot)
        if person is None:
            return
        self._bump(person.user_id)
        person.rollback()
        self._active[robot] = person

    def end_game(self, robot: str, completed: bool) -> list[Update]:
        """The game on ``robot`` ended; returns the last updates to store."""
        person = self._active.pop(robot, None)
        if person is None:
            return []
        person.begin_change()
        self._ending[robot] = person
        if person.controller is None or person.controller.done:
            return []
        if person.controller.awaiting_outcome and completed:
            # The game's end is the last behaviour's outcome: its cost, and nothing after it.
            # A game stopped part-way tells nothing of where that behaviour led: no update.
            self._bump(person.user_id)  # before the tables change: no cached answer outlives them
            person.controller.observe(self._cost(person), person.last_obs, True, False, UNTIMED_INTERACTION_S)
        return self._updates(person)

    def choose(self, s: Situation) -> Choice | None:
        """The next behaviour for the game on ``s.robot`` (learning from the last one first)."""
        person = self._active.get(s.robot)
        if person is None:
            return None
        person.begin_change()
        obs = self.observation(s, person.last_primitive)
        stressed = s.user_state == "stressed"
        learn = self.settings.online and person.learn
        self._bump(person.user_id)  # before the tables change: no cached answer outlives them
        reward = None
        if person.controller is None or person.controller.done:
            person.controller = person.agent.start(obs, mode="recursive", learn=learn, explore=False)
        else:
            relieved = self.relief_outcome(person.was_stressed, stressed, person.start_rise, s.arousal_rise_bpm)
            cost = self._cost(person)
            if learn and person.was_stressed and person.last_primitive is not None:
                person.agent.learn_relief(person.agent.family_of(person.last_primitive), relieved,
                                          self.settings.relief_reward, self.settings.relief_prior_weight)
            reward = cost + self.settings.relief_reward * relieved
            person.controller.observe(cost, obs, False, False, _took(person.last_world_s, s.world_s))
            if person.controller.done:
                person.controller = person.agent.start(obs, mode="recursive", learn=learn, explore=False)
        greedy = person.agent.greedy_action(obs)
        person.controller.explore = learn and stressed and self.settings.explore_epsilon > 0
        action = person.controller.act()
        person.last_obs, person.was_stressed, person.start_rise = obs, stressed, s.arousal_rise_bpm
        person.last_world_s = s.world_s
        prim = PRIMITIVES[action]
        person.last_primitive = prim.name
        values = self.root_values(person.agent, obs)
        return Choice(prim.behaviour, explored=action != greedy, values=values, variant=prim.variant,
                      primitive=prim.name, reward=reward, updates=tuple(self._updates(person)))

    def relief_outcome(self, was_stressed: bool, stressed: bool, start_rise: float | None,
                       end_rise: float | None) -> float:
        """The relief outcome (0..1) of the last behaviour (see ``relief_signal``).

        Args:
            was_stressed: The person read stressed when the behaviour was chosen.
            stressed: They read stressed now.
            start_rise: Their heart-rate rise over baseline when it was chosen (None: unknown).
            end_rise: Their rise now.
        """
        if not was_stressed:
            return 0.0
        if self.settings.relief_signal == "graded" and start_rise is not None and end_rise is not None:
            ref = max(start_rise, self.settings.relief_reference_bpm)
            return min(1.0, max(0.0, (ref - end_rise) / ref))
        return 0.0 if stressed else 1.0

    def _cost(self, person: _Person) -> float:
        """Stage 1's estimate of the last primitive's reward where it was played."""
        prim = self.graph.primitives[person.last_primitive] if person.last_primitive else None
        assert self.stage1 is not None
        if prim is None or person.controller is None or person.controller.state is None:
            return -1.0
        return self.stage1.tables.v.get((prim.name, prim.key(person.controller.state)), -1.0)

    def _updates(self, person: _Person) -> list[Update]:
        self._bump(person.user_id)
        t = person.agent.tables
        out: list[Update] = []
        for name, table in (("v", t.v), ("c", t.c), ("ci", t.c_inside)):
            if not isinstance(table, RecordingDict):
                continue
            for k in table.take():
                if name == "v":
                    node, key = k
                    out.append(Update("v", node, _key_text(key), "", float(table[k])))
                else:
                    node, key, child = k
                    out.append(Update(name, node, _key_text(key), child, float(table[k])))
        for name, table in ((RELIEF_TABLE, person.agent.relief), (RELIEF_COUNT_TABLE, person.agent.relief_n)):
            for family in table.take():
                out.append(Update(name, self.graph.root, _key_text(_NO_KEY), family, float(table[family])))
        return out

    # -- explanations ------------------------------------------------------------------------
    def observation(self, s: Situation, last_primitive: str | None) -> tuple[int, ...]:
        """The task observation for a live situation."""
        return (
            A[last_primitive] if last_primitive in A else START,
            H.get(s.human_act, H["none"]),
            min(2, max(0, s.face_up)),
            int(s.face_up_match),
            int(s.answer_known),
            U.get(s.user_state, U["neutral"]),
        )

    def root_values(self, agent: MaxQAgent, obs: Any) -> dict[str, float]:
        """The Root's choice values ``V + C~`` of the families available in ``obs``.

        For a person who reads stressed these include their relief values (see
        :class:`PersonAgent`); otherwise they are ``Q(Root, s, family)``.
        """
        return _rounded(agent.choice(obs)[1])

    def explain(self, agent: MaxQAgent, state: dict[str, Any] | tuple[int, ...],
                user_id: str | None = None) -> dict[str, Any]:
        """The greedy choice for a described state (or an observation): primitive, path and root values.

        Answers are cached per (person, version of their values, state), and the sub-task values
        behind them are memoised per (person, version) by what each sub-task reads of the state
        (:meth:`MaxQAgent.explain`'s ``memo``): a person's values only change through this
        policy, which bumps their version, so neither is ever stale.
        """
        obs = state if isinstance(state, tuple) else parse_state(state)
        version = (agent.serial, user_id, self._versions.get(user_id, 0))
        key = (*version, obs)
        hit = self._explained.get(key)
        if hit is not None:
            return hit
        memo = self._memos.get(version)
        if memo is None:
            memo = self._memos[version] = {}
            while len(self._memos) > 16:
                self._memos.popitem(last=False)
        answer = self._explain(agent, obs, memo)
        self._explained[key] = answer
        while len(self._explained) > 4096:
            self._explained.popitem(last=False)
        return answer

    def _explain(self, agent: MaxQAgent, obs: tuple[int, ...], memo: dict | None = None) -> dict[str, Any]:
        path, values = agent.choice(obs, memo=memo)
        prim = self.graph.primitives[path[-1]]
        return {"primitive": prim.name, "behaviour": PRIMITIVES[prim.action].behaviour,
                "family": PRIMITIVES[prim.action].family, "path": list(path),
                "values": _rounded(values)}


def _rounded(values: dict[str, float]) -> dict[str, float]:
    return {c: round(v, 3) for c, v in values.items()}


_NAMED = {  # variable -> (its names -> index, default)
    "last_robot": ({name: i for i, name in enumerate([p.name for p in PRIMITIVES] + ["start"])}, "start"),
    "human_act": ({name: i for i, name in enumerate(HUMAN_ACTS)}, "none"),
    "user_state": ({name: i for i, name in enumerate(USER_STATES)}, "neutral"),
}
_COUNTS = {"face_up": 2, "match": 1, "answer_known": 1}  # variable -> largest value (default 0)
_KNOWN = frozenset(OBS_FIELDS)


def parse_state(state: dict[str, Any]) -> tuple[int, ...]:
    """An observation from named variables (see :class:`common.messages.deliberation.PolicyRequest`).

    Raises:
        ValueError: naming the variable and the values it may take.
    """
    if not _KNOWN.issuperset(state):
        unknown = set(state) - _KNOWN
        raise ValueError(f"unknown state variables {sorted(unknown)}; known: {list(OBS_FIELDS)}")

    def named(name: str) -> int:
        index, default = _NAMED[name]
        raw = state.get(name, default)
        try:
            return index[raw]
        except (KeyError, TypeError):  # TypeError: an unhashable value
            raise ValueError(f"{name} must be one of {list(index)}, not {raw!r}") from None

    def count(name: str) -> int:
        raw = state.get(name, 0)
        if type(raw) is not int or not 0 <= raw <= _COUNTS[name]:
            raise ValueError(f"{name} must be an integer 0..{_COUNTS[name]}, not {raw!r}")
        return raw

    return (named("last_robot"), named("human_act"), count("face_up"), count("match"), count("answer_known"),
            named("user_state"))
