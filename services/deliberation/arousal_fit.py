"""Fitting deliberation's ``fitted`` arousal model from labelled logs (``brian physio fit-arousal``).

A log is JSON lines: an optional header ``{"type": "header", "features": [...]}`` naming the
tracked features (:data:`~services.deliberation.arousal_model.FEATURES`), then one row per
labelled moment, ``{"at": "grid" | "decision", "features": {name: value}, "label": 0 | 1}``
(high arousal). ``python -m benchmarks.physio --arousal-log`` writes them from the simulator,
labelled with the simulated person's true state; on a real robot the labels are self-reports.
"""

from __future__ import annotations

import json
import math
from pathlib import Path
from typing import Any, Literal

import numpy as np

from services.deliberation.arousal_model import (
    FEATURES, PARAMS_FORMAT, PARAMS_VERSION, ArousalModelError, ArousalParams, Design, design_inputs, design_matrix,
    probabilities,
)


def fit_logistic(x: np.ndarray, y: np.ndarray, l2: float = 1e-3, max_iter: int = 50,
                 tol: float = 1e-9) -> np.ndarray:
    """Logistic regression by Newton's method (IRLS) with a small ridge on every coefficient.

    Args:
        x: (n, k) design matrix (include a column of ones for an intercept).
        y: (n,) labels 0/1.
        l2: Ridge strength, in units of the summed log-likelihood (keeps separable data finite).

    Returns:
        The (k,) coefficients.
    """
    x = np.asarray(x, dtype=float)
    y = np.asarray(y, dtype=float)
    if x.ndim != 2 or y.shape != (x.shape[0],) or x.shape[0] == 0:
        raise ArousalModelError(f"bad shapes for fitting: x {x.shape}, y {y.shape}")
    w = np.zeros(x.shape[1])
    ridge = l2 * np.eye(x.shape[1])
    for _ in range(max_iter):
        p = probabilities(x, w)
        grad = x.T @ (p - y) + l2 * w
        hess = ridge.copy()
        pq = p * (1.0 - p)
        for i in range(0, x.shape[0], 50_000):  # in chunks: the binned design has ~320 columns
            xc = x[i:i + 50_000]
            hess += (xc * pq[i:i + 50_000, None]).T @ xc
        step = np.linalg.solve(hess, grad)
        w -= step
        if np.max(np.abs(step)) < tol:
            break
    return w


def read_log(path: Path | str) -> list[dict[str, Any]]:
    """The rows of a labelled log: JSON lines, each ``{"features": {name: value}, "label": 0|1,
    "matched": bool, ...}`` (other keys are kept); lines with ``"type": "header"`` are skipped.

    Raises:
        ArousalModelError: naming the file and line of the first row that cannot be used.
    """
    path = Path(path)
    rows: list[dict[str, Any]] = []
    try:
        lines = path.read_text(encoding="utf-8").splitlines()
    except OSError as exc:
        raise ArousalModelError(f"{path}: cannot be read: {exc}") from None
    for n, line in enumerate(lines, 1):
        if not line.strip():
            continue
        try:
            row = json.loads(line)
        except json.JSONDecodeError as exc:
            raise ArousalModelError(f"{path}:{n}: not JSON ({exc.msg})") from None
        if not isinstance(row, dict):
            raise ArousalModelError(f"{path}:{n}: not an object")
        if row.get("type") == "header":
            named = row.get("features")
            if named is not None and list(named) != list(FEATURES):
                raise ArousalModelError(f"{path}:{n}: the log's features {named} are not this code's {list(FEATURES)}")
            continue
        feats = row.get("features")
        if not isinstance(feats, dict):
            raise ArousalModelError(f"{path}:{n}: no 'features' object")
        missing = [f for f in FEATURES if f not in feats]
        if missing:
            raise ArousalModelError(f"{path}:{n}: features missing {missing} (a log from other code?)")
        bad = [f for f in FEATURES if not isinstance(feats[f], (int, float)) or isinstance(feats[f], bool)
               or not math.isfinite(feats[f])]
        if bad:
            raise ArousalModelError(f"{path}:{n}: features not finite numbers: {bad}")
        if row.get("label") not in (0, 1) or isinstance(row.get("label"), bool):
            raise ArousalModelError(f"{path}:{n}: 'label' must be 0 or 1 (high arousal), got {row.get('label')!r}")
        rows.append(row)
    if not rows:
        raise ArousalModelError(f"{path}: no labelled rows")
    return rows


def _side_threshold(sets: list[tuple[np.ndarray, np.ndarray]]) -> float:
    """The threshold on P(high) that maximises the lowest recall, of high and of low, over every
    (probabilities, labels) set given (sets lacking a level are skipped); 0.5 on ties' side."""
    sets = [(p, y) for p, y in sets if len(y)]
    best, best_t = -1.0, 0.5
    for t in np.round(np.arange(0.05, 0.951, 0.01), 2):
        recalls = []
        for p, y in sets:
            pred = p > t
            if (y == 1).any():
                recalls.append(pred[y == 1].mean())
            if (y == 0).any():
                recalls.append((~pred[y == 0]).mean())
        worst = min(recalls) if recalls else 0.0
        if worst > best + 1e-12 or (abs(worst - best) <= 1e-12 and abs(t - 0.5) < abs(best_t - 0.5)):
            best, best_t = worst, float(t)
    return best_t


MIN_THRESHOLD_ROWS = 20
"""Rows of each arousal level a side needs among the decision rows for them to count."""


ThresholdsOn = Literal["both", "grid", "decisions"]


def fit_arousal(rows: list[dict[str, Any]], l2: float = 1.0, thresholds_on: ThresholdsOn = "both",
                provenance: dict[str, Any] | None = None, exclude: frozenset[str] = frozenset(),
                design: Design = "binned") -> ArousalParams:
    """Fit the logistic model and its two thresholds from labelled rows (:func:`read_log`).

    Rows are of two kinds (``"at"``): ``grid`` (or no ``at``), one per heart-rate sample (the
    state deliberation holds), and ``decision``, the features the robot decided on with the
    label at that moment (the state it acts on; the moments a real deployment would ask for a
    self-report). The coefficients maximise the penalised likelihood of the grid rows' labels.
    Each side's threshold (after a match: excited vs pleased; otherwise stressed vs neutral)
    maximises the lowest of its two states' recalls over the grid rows and, when that side has
    at least :data:`MIN_THRESHOLD_ROWS` of each level there, the decision rows too: the user
    state must be right in every state, both where it is held and where it is acted on.
    ``thresholds_on`` ``grid`` or ``decisions`` uses only those rows (``decisions`` falls back
    to the grid for a side without enough decision rows).

    Args:
        rows: Labelled rows.
        l2: Ridge on the coefficients (in units of the summed log-likelihood; 1 is negligible
            against the ~10^5 rows of a training log, but keeps near-separable features finite).
        thresholds_on: Which rows set the thresholds.
        provenance: Extra keys for the file's ``provenance``.
        exclude: Inputs to leave out (their coefficients are 0), for ablations.
        design: ``binned`` (default) or ``compact`` (:func:`design_inputs`).
    """
    grid = [r for r in rows if r.get("at", "grid") == "grid"]
    decisions = [r for r in rows if r.get("at") == "decision"]
    if not grid:
        raise ArousalModelError("no grid rows to fit on (rows with \"at\": \"grid\" or no \"at\")")

    inputs = design_inputs(design)
    keep = np.array([name not in exclude for name in inputs], dtype=float)

    def matrix(rs: list[dict[str, Any]]) -> tuple[np.ndarray, np.ndarray]:
        return (design_matrix([r["features"] for r in rs], design) * keep,
                np.array([int(r["label"]) for r in rs]))

    x, y = matrix(grid)
    coef = fit_logistic(x, y, l2=l2)
    mi = inputs.index("matched")
    thresholds: dict[str, float] = {}
    chosen_on: dict[str, str] = {}
    xd, yd = matrix(decisions)
    for side, want in (("matched", True), ("unmatched", False)):
        use_decisions = thresholds_on != "grid" and _enough(xd, yd, mi, want)
        use_grid = thresholds_on != "decisions" or not use_decisions
        sets, used = [], []
        for label, use, (xs, ys) in (("grid", use_grid, (x, y)), ("decisions", use_decisions, (xd, yd))):
            if use:
                sel = (xs[:, mi] > 0.5) == want
                sets.append((probabilities(xs[sel], coef), ys[sel]))
                used.append(label)
        chosen_on[side] = "+".join(used)
        thresholds[side] = _side_threshold(sets)
    return ArousalParams(format=PARAMS_FORMAT, version=PARAMS_VERSION, design=design, features=list(inputs),
                         coef=[round(float(c), 6) for c in coef], threshold_matched=thresholds["matched"],
                         threshold_unmatched=thresholds["unmatched"],
                         provenance={"grid_rows": len(grid), "decision_rows": len(decisions),
                                     "high_share": round(float(y.mean()), 4), "l2": l2,
                                     "thresholds_on": chosen_on}
                         | ({"excluded": sorted(exclude)} if exclude else {}) | (provenance or {}))


def _enough(x: np.ndarray, y: np.ndarray, mi: int, want: bool) -> bool:
    if not len(y):
        return False
    ys = y[(x[:, mi] > 0.5) == want]
    return min(int((ys == 1).sum()), int((ys == 0).sum())) >= MIN_THRESHOLD_ROWS
