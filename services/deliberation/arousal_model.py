"""Arousal estimators: how deliberation turns heart-rate samples (and the game) into high/low.

The user state is ``fuse(arousal, last round matched)`` (paper Table 1,
:func:`services.deliberation.user_state.fuse`). What decides *arousal* is an estimator chosen
by name (``deliberation.arousal.model``):

- ``rule``: the physio pipeline's own reading, the paper's rule (high when a sample is more
  than 5 bpm over the game's baseline). Deliberation passes it on unchanged.
- ``fitted`` (default): a logistic model of P(high arousal | heart-rate features, game context), fitted
  from labelled logs (:mod:`services.deliberation.arousal_fit`, ``brian physio fit-arousal``), crossed with the last
  round's outcome by the same table. High when P exceeds the threshold fitted for that side of
  the table (after a match: excited vs pleased; otherwise stressed vs neutral). Its inputs are
  one of two *designs* over the tracked features, named in the parameter file: ``compact``
  (15 inputs, the features themselves) or ``binned`` (a table over the seconds since the last
  outcome x the heart's rise, per side, plus a few features: the bundled one).

Both see the same inputs in the same order, from deliberation's brain and from the physio
benchmark's stand-in robot alike: :meth:`ArousalEstimator.start_game`,
:meth:`~ArousalEstimator.outcome` (a round ended), :meth:`~ArousalEstimator.robot_act` (a
behaviour started) and :meth:`~ArousalEstimator.sample` (one 2 Hz heart-rate sample), each
with its world time in seconds. :class:`ArousalFeatures` computes the features for both, so a
log written while the rule runs (what a deployment would record next to self-reports) holds
exactly what the fitted model will see.

The bundled parameters (``arousal_fitted.json``) are ours, fitted on the project's simulated
people, not on anyone's self-report; a real deployment should refit them on self-reports.
"""

from __future__ import annotations

import json
import math
from collections import deque
from collections.abc import Iterable
from pathlib import Path
from typing import Any, Literal, Protocol

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError, field_validator, model_validator

from common.backends import BackendRegistry
from common.config import ConfigError, Section

BUNDLED_PARAMS = Path(__file__).with_name("arousal_fitted.json")
"""The fitted parameters shipped with the code (fitted on the simulator; see the module doc)."""

PARAMS_FORMAT = "brian.arousal.logistic"
PARAMS_VERSION = 1

FEATURES: tuple[str, ...] = (
    "bias",
    "delta",
    "delta_mean_2s",
    "slope_4s",
    "matched",
    "delta_x_matched",
    "match_quick",
    "mismatch_quick",
    "match_recent",
    "mismatch_recent",
    "match_fading",
    "mismatch_fading",
    "mismatch_streak",
    "support_recent",
    "instruct_recent",
    "since_outcome_s",
)
"""What :class:`ArousalFeatures` tracks (and a log holds), in order."""

COMPACT: tuple[str, ...] = FEATURES[:-1]
"""The ``compact`` design's inputs: every tracked feature but ``since_outcome_s``."""

BASICS: tuple[str, ...] = ("bias", "delta", "delta_mean_2s", "slope_4s", "matched", "mismatch_streak",
                           "support_recent", "instruct_recent")
"""The ``binned`` design's inputs besides its table."""

TIME_EDGES_S: tuple[float, ...] = (0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 8.0, 10.0, 13.0, 17.0, 25.0, 40.0)
"""Lower edges of the ``binned`` design's bins of seconds since the last outcome (the last is open)."""
DELTA_EDGES_BPM: tuple[float, ...] = (0.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0, 8.0, 10.0, 13.0)
"""Inner edges of its bins of the 2 s mean rise over the baseline (below 0, 0-2, ..., 13 and over)."""
SINCE_CAP_S = 3600.0
"""``since_outcome_s`` before any round, or later than this."""

QUICK_S = 1.5
RECENT_S = 4.0
FADING_S = 15.0
ROBOT_ACT_S = 6.0
MEAN_WINDOW_S = 2.0
SLOPE_WINDOW_S = 4.0
STREAK_CAP = 4


class ArousalModelError(ValueError):
    """Parameters or a log that cannot be used, with what is wrong in the message."""


class ArousalSettings(Section):
    """Which arousal estimator deliberation uses (``deliberation.arousal``).

    Attributes:
        model: ``fitted`` (the default: the logistic model over heart rate and game context,
            measured in ``docs/physio.md``, "A fitted estimator") or ``rule`` (physio's
            reading: the paper's rule as it is).
        params_file: The fitted model's parameters (default: the bundled ``arousal_fitted.json``,
            fitted on the simulator). A file that cannot be used makes deliberation fall back to
            ``rule`` and say so in its status.
    """

    model: str = "fitted"
    params_file: Path | None = None

    @field_validator("model")
    @classmethod
    def _known(cls, v: str) -> str:
        if v not in ESTIMATORS.names:
            raise ValueError(f"unknown arousal model {v!r}; valid: {', '.join(ESTIMATORS.names)}")
        return v


# -- features ------------------------------------------------------------------------------------


def _decay(now_s: float, since_s: float | None, tau_s: float) -> float:
    return 0.0 if since_s is None else math.exp(-max(0.0, now_s - since_s) / tau_s)


class ArousalFeatures:
    """The fitted model's features, kept up to date from the game's events and the samples.

    Per valid sample at world time ``t`` with ``delta`` bpm over the baseline:

    - ``bias`` 1; ``delta``; ``delta_mean_2s``: the mean delta of the valid samples of the last
      2 s (4 at 2 Hz, this one included); ``slope_4s``: their least-squares slope over the last
      4 s (8 samples) in bpm/s, 0 with fewer than 3;
    - ``matched``: 1 if the last round matched (0 before any round); ``delta_x_matched``;
    - ``match_recent`` / ``mismatch_recent``: ``exp(-s / 4 s)`` with ``s`` the seconds since the
      last round ended, on the side of its outcome (0 on the other, and before any round);
      ``match_quick`` / ``mismatch_quick`` the same with 1.5 s, ``match_fading`` /
      ``mismatch_fading`` with 15 s;
    - ``mismatch_streak``: mismatches in a row up to the last round, capped at 4, over 4;
    - ``support_recent`` / ``instruct_recent``: ``exp(-s / 6 s)`` since the robot last began
      an ``encourage`` or ``help*`` behaviour / an ``instruct.*`` one;
    - ``since_outcome_s``: the seconds since the last round ended (3600 before any, and at most).

    Invalid samples (no baseline yet, sensor trouble) have no features and leave the history.
    """

    def __init__(self) -> None:
        """A tracker for one game (call :meth:`start_game` at each game)."""
        self.start_game(0.0)

    def start_game(self, now_s: float) -> None:
        """Forget the previous game."""
        self._history: deque[tuple[float, float]] = deque()
        self.last_matched: bool | None = None
        self._outcome_s: float | None = None
        self._streak = 0
        self._support_s: float | None = None
        self._instruct_s: float | None = None
        self.last: dict[str, float] | None = None

    def outcome(self, now_s: float, matched: bool) -> None:
        """A round ended at ``now_s``."""
        self.last_matched, self._outcome_s = matched, now_s
        self._streak = 0 if matched else self._streak + 1

    def robot_act(self, now_s: float, behaviour: str) -> None:
        """The robot began ``behaviour`` at ``now_s``."""
        if behaviour == "encourage" or behaviour.split(".")[0] == "help":
            self._support_s = now_s
        elif behaviour.startswith("instruct."):
            self._instruct_s = now_s

    def sample(self, now_s: float, delta_bpm: float | None) -> dict[str, float] | None:
        """Take one sample (``delta_bpm`` None when invalid); its features, or None."""
        if delta_bpm is None or not math.isfinite(delta_bpm):
            self.last = None
            return None
        h = self._history
        h.append((now_s, float(delta_bpm)))
        while h and h[0][0] <= now_s - SLOPE_WINDOW_S + 1e-6:
            h.popleft()
        recent = [d for t, d in h if t > now_s - MEAN_WINDOW_S + 1e-6]
        m = 1.0 if self.last_matched else 0.0
        since = self._outcome_s
        f = {
            "bias": 1.0,
            "delta": float(delta_bpm),
            "delta_mean_2s": sum(recent) / len(recent),
            "slope_4s": _slope(h),
            "matched": m,
            "delta_x_matched": m * float(delta_bpm),
            "match_quick": m * _decay(now_s, since, QUICK_S),
            "mismatch_quick": (1.0 - m) * _decay(now_s, since, QUICK_S),
            "match_recent": m * _decay(now_s, since, RECENT_S),
            "mismatch_recent": (1.0 - m) * _decay(now_s, since, RECENT_S),
            "match_fading": m * _decay(now_s, since, FADING_S),
            "mismatch_fading": (1.0 - m) * _decay(now_s, since, FADING_S),
            "mismatch_streak": min(self._streak, STREAK_CAP) / STREAK_CAP,
            "support_recent": _decay(now_s, self._support_s, ROBOT_ACT_S),
            "instruct_recent": _decay(now_s, self._instruct_s, ROBOT_ACT_S),
            "since_outcome_s": SINCE_CAP_S if since is None else min(SINCE_CAP_S, max(0.0, now_s - since)),
        }
        self.last = f
        return f


def _slope(points: Iterable[tuple[float, float]]) -> float:
    pts = list(points)
    if len(pts) < 3:
        return 0.0
    t0 = pts[-1][0]
    ts = [t - t0 for t, _ in pts]
    mt = sum(ts) / len(ts)
    md = sum(d for _, d in pts) / len(pts)
    var = sum((t - mt) ** 2 for t in ts)
    return 0.0 if var <= 0.0 else sum((t - mt) * (d - md) for t, (_, d) in zip(ts, pts)) / var


# -- estimators ----------------------------------------------------------------------------------


class ArousalEstimator(Protocol):
    """What deliberation and the benchmark call, in world seconds."""

    name: str
    features: ArousalFeatures

    def start_game(self, now_s: float) -> None: ...
    def outcome(self, now_s: float, matched: bool) -> None: ...
    def robot_act(self, now_s: float, behaviour: str) -> None: ...
    def sample(self, now_s: float, valid: bool, delta_bpm: float | None, rule_arousal: str) -> str: ...


class _Base:
    name = ""

    def __init__(self) -> None:
        self.features = ArousalFeatures()

    def start_game(self, now_s: float) -> None:
        """A game starts: forget the last one."""
        self.features.start_game(now_s)

    def outcome(self, now_s: float, matched: bool) -> None:
        """A round ended."""
        self.features.outcome(now_s, matched)

    def robot_act(self, now_s: float, behaviour: str) -> None:
        """The robot began a behaviour."""
        self.features.robot_act(now_s, behaviour)


class RuleArousal(_Base):
    """The pipeline's reading as it is (the paper's rule); still tracks the features, so that a
    log written while it runs holds what the fitted model would see."""

    name = "rule"

    @classmethod
    def from_settings(cls, settings: ArousalSettings) -> RuleArousal:
        """Nothing to configure."""
        return cls()

    def sample(self, now_s: float, valid: bool, delta_bpm: float | None, rule_arousal: str) -> str:
        """``rule_arousal`` for a valid sample, else ``unknown``."""
        self.features.sample(now_s, delta_bpm if valid else None)
        return rule_arousal if valid else "unknown"


class FittedArousal(_Base):
    """High arousal when the fitted P(high | features) exceeds its side's threshold."""

    name = "fitted"

    def __init__(self, params: ArousalParams) -> None:
        """Args:
        params: Validated parameters (:func:`load_params`).
        """
        super().__init__()
        self.params = params
        self._coef = np.array(params.coef)
        self.probability: float | None = None

    @classmethod
    def from_settings(cls, settings: ArousalSettings) -> FittedArousal:
        """Load the parameters named by ``settings`` (raises :class:`ArousalModelError`)."""
        return cls(load_params(settings.params_file or BUNDLED_PARAMS))

    def sample(self, now_s: float, valid: bool, delta_bpm: float | None, rule_arousal: str) -> str:
        """``high`` / ``low`` from the model; ``unknown`` for an invalid sample, as the rule. A
        valid sample without a rise over the baseline (physio never sends one, but a source
        might) has nothing for the model to work from: physio's own reading is passed on."""
        f = self.features.sample(now_s, delta_bpm if valid else None)
        if f is None:
            self.probability = None
            return rule_arousal if valid else "unknown"
        x = design_matrix([f], self.params.design, self.params.time_edges_s, self.params.delta_edges_bpm)
        self.probability = p = float(probabilities(x, self._coef)[0])
        threshold = self.params.threshold_matched if f["matched"] else self.params.threshold_unmatched
        return "high" if p > threshold else "low"


ESTIMATORS: BackendRegistry = BackendRegistry(
    "arousal model",
    {"rule": "services.deliberation.arousal_model:RuleArousal",
     "fitted": "services.deliberation.arousal_model:FittedArousal"},
)


def make_estimator(settings: ArousalSettings) -> ArousalEstimator:
    """The estimator ``settings.model`` names.

    Raises:
        ConfigError: an unknown name.
        ArousalModelError: the fitted model's parameter file cannot be used (with why).
    """
    return ESTIMATORS.load(settings.model).from_settings(settings)


def estimator_or_rule(settings: ArousalSettings) -> tuple[ArousalEstimator, str | None]:
    """The configured estimator, or the rule with the reason when it cannot be built."""
    try:
        return make_estimator(settings), None
    except (ArousalModelError, ConfigError) as exc:
        return RuleArousal(), f"arousal model {settings.model!r} refused ({exc}); using the rule"


def probabilities(x: np.ndarray, coef: np.ndarray) -> np.ndarray:
    """P(high arousal) of each row of a design matrix under the logistic coefficients ``coef``
    (the linear term clipped to +-35, where P is within 1e-15 of 0 or 1)."""
    return 1.0 / (1.0 + np.exp(-np.clip(x @ coef, -35.0, 35.0)))


# -- designs -------------------------------------------------------------------------------------

Design = Literal["compact", "binned"]


def _delta_labels(edges: tuple[float, ...] | list[float]) -> list[str]:
    return [f"d<{edges[0]:g}"] + [f"d{a:g}-{b:g}" for a, b in zip(edges, edges[1:])] + [f"d{edges[-1]:g}+"]


def design_inputs(design: Design, time_edges_s: list[float] | tuple[float, ...] = TIME_EDGES_S,
                  delta_edges_bpm: list[float] | tuple[float, ...] = DELTA_EDGES_BPM) -> tuple[str, ...]:
    """The names of a design's inputs, in the order of its coefficients.

    ``binned``: :data:`BASICS`, then for each side (``unmatched``, ``matched``) one indicator
    per bin of seconds since the outcome (``matched_t4``: 4 s up to the next edge), then one per
    (time bin, bin of the 2 s mean rise) (``matched_t4_d5-6``).
    """
    if design == "compact":
        return COMPACT
    times = [f"t{t:g}" for t in time_edges_s]
    deltas = _delta_labels(delta_edges_bpm)
    return (BASICS + tuple(f"{side}_{t}" for side in ("unmatched", "matched") for t in times)
            + tuple(f"{side}_{t}_{d}" for side in ("unmatched", "matched") for t in times for d in deltas))


def design_matrix(feature_rows: list[dict[str, float]], design: Design,
                  time_edges_s: list[float] | tuple[float, ...] = TIME_EDGES_S,
                  delta_edges_bpm: list[float] | tuple[float, ...] = DELTA_EDGES_BPM) -> np.ndarray:
    """The (rows, inputs) matrix of a design for tracked-feature rows (one row: one sample),
    shared by fitting and by the live estimator."""
    names = COMPACT if design == "compact" else BASICS
    base = np.array([[float(f[k]) for k in names] for f in feature_rows]).reshape(len(feature_rows), len(names))
    if design == "compact":
        return base
    n_t, n_d = len(time_edges_s), len(delta_edges_bpm) + 1
    since = np.array([float(f["since_outcome_s"]) for f in feature_rows])
    rise = np.array([float(f["delta_mean_2s"]) for f in feature_rows])
    side = base[:, BASICS.index("matched")] > 0.5
    ti = np.clip(np.searchsorted(np.asarray(time_edges_s), since, side="right") - 1, 0, n_t - 1)
    di = np.searchsorted(np.asarray(delta_edges_bpm), rise, side="right")
    cell = side * n_t + ti
    rows = np.arange(len(feature_rows))
    times = np.zeros((len(feature_rows), 2 * n_t))
    times[rows, cell] = 1.0
    table = np.zeros((len(feature_rows), 2 * n_t * n_d))
    table[rows, cell * n_d + di] = 1.0
    return np.hstack([base, times, table])


# -- parameters ----------------------------------------------------------------------------------


class ArousalParams(BaseModel):
    """The fitted model's parameter file (JSON).

    Attributes:
        format: ``brian.arousal.logistic``.
        version: 1.
        design: ``compact`` or ``binned`` (:func:`design_inputs`).
        features: The design's input names, exactly as :func:`design_inputs` gives them.
        coef: One logistic coefficient per input.
        time_edges_s: The ``binned`` design's time bins (lower edges, from 0, increasing).
        delta_edges_bpm: Its bins of the heart's rise (inner edges, increasing).
        threshold_matched: P(high) above which arousal is high after a match.
        threshold_unmatched: The same after a mismatch (and before any round).
        provenance: What it was fitted on and the command that regenerates it.
    """

    model_config = ConfigDict(extra="forbid", frozen=True, allow_inf_nan=False)

    format: Literal["brian.arousal.logistic"]
    version: Literal[1]
    design: Design
    time_edges_s: list[float] = Field(default_factory=lambda: list(TIME_EDGES_S))
    delta_edges_bpm: list[float] = Field(default_factory=lambda: list(DELTA_EDGES_BPM))
    features: list[str]
    coef: list[float]
    threshold_matched: float = Field(gt=0.0, lt=1.0)
    threshold_unmatched: float = Field(gt=0.0, lt=1.0)
    provenance: dict[str, Any] = Field(default_factory=dict)

    @field_validator("time_edges_s", "delta_edges_bpm")
    @classmethod
    def _increasing(cls, v: list[float]) -> list[float]:
        if not v or any(b <= a for a, b in zip(v, v[1:])):
            raise ValueError("bin edges must be a non-empty, strictly increasing list")
        return v

    @model_validator(mode="after")
    def _inputs_match(self) -> ArousalParams:
        if self.time_edges_s[0] != 0.0:
            raise ValueError("time_edges_s must start at 0")
        want = design_inputs(self.design, self.time_edges_s, self.delta_edges_bpm)
        if tuple(self.features) != want:
            missing = [f for f in want if f not in self.features]
            extra = [f for f in self.features if f not in want]
            detail = "; ".join(x for x in (f"missing {missing[:5]}" + (" ..." if len(missing) > 5 else "") if missing else "",
                                            f"unknown {extra[:5]}" + (" ..." if len(extra) > 5 else "") if extra else "")
                               if x) or "in another order"
            raise ValueError(f"features do not match this code's {self.design} design ({detail}): "
                             "refit with brian physio fit-arousal")
        if len(self.coef) != len(want):
            raise ValueError(f"{len(self.coef)} coefficients for {len(want)} inputs")
        return self


def load_params(path: Path | str) -> ArousalParams:
    """Read and check a parameter file.

    Raises:
        ArousalModelError: naming the file and what is wrong (missing, not JSON, a field).
    """
    path = Path(path)
    try:
        data = json.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise ArousalModelError(f"{path}: no such parameter file") from None
    except (OSError, UnicodeDecodeError) as exc:
        raise ArousalModelError(f"{path}: cannot be read: {exc}") from None
    except json.JSONDecodeError as exc:
        raise ArousalModelError(f"{path}: not JSON (line {exc.lineno}: {exc.msg})") from None
    try:
        return ArousalParams.model_validate(data)
    except ValidationError as exc:
        errors = "; ".join(f"{'.'.join(str(p) for p in e['loc']) or 'file'}: {e['msg']}" for e in exc.errors())
        raise ArousalModelError(f"{path}: not usable arousal parameters: {errors}") from None


def save_params(params: ArousalParams, path: Path | str) -> None:
    """Write ``params`` as JSON, one key a line."""
    data = params.model_dump(mode="json")
    body = ",\n".join(f" {json.dumps(k)}: {json.dumps(v)}" for k, v in data.items())
    Path(path).write_text("{\n" + body + "\n}\n", encoding="utf-8")
