"""From a raw decoder result to scored hypotheses: features, calibrated confidence, rejection.

Three confidences are computed for the best hypothesis:

* ``word_mean``: the mean of the per-word lattice posteriors, the paper's "averaged per-word
  confidence" (Julius CM scores there, pocketsphinx posteriors here);
* ``nbest``: the best hypothesis's meaning's share of the N-best probability mass (a softmax
  of path scores over the distinct sentences, partial paths included, each meaning counted once
  with its best sentence: :func:`meaning_mass`), so that synonyms ("yes", "yeah") no longer
  split it;
* ``calibrated``: a logistic model over those, the best path's acoustic score per frame and which
  slots the meaning has (spoken letters are the classic confusable set: b, c, d), fitted
  on a synthetic training corpus whose voices and sentences the benchmark does not use
  (``calibration.json``; refit with ``brian speech calibrate``). It estimates the probability
  that the meaning is right.

The N-best alternatives share what the best one leaves, ``1 - p(best)``, in proportion to their
N-best mass, so their confidences are on the same scale, and never above the best one's (a
leftover share is not an estimate of its own). The hypotheses are published best first by the
confidence in use, the best path's meaning first: an alternative at the cap ties with it, which
the clarifier treats as close hypotheses to confirm one by one.
"""

from __future__ import annotations

import json
import math
from collections.abc import Sequence
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from services.speech.decoder import RawResult
from services.speech.language import Language, Meaning

CALIBRATION_FILE = Path(__file__).with_name("calibration.json")
CONFIDENCES = ("calibrated", "nbest", "word_mean")
FEATURES = ("nbest_logit", "acoustic_per_frame", "word_mean", "word_min", "has_cell", "has_card")


class CalibrationError(ValueError):
    """A calibration file that cannot be used (missing, not JSON, not a model of the features)."""


@dataclass(frozen=True)
class Calibration:
    """A logistic model of P(meaning right | features).

    Parameters:
        temperature: Softmax temperature over N-best log scores.
        weights: One weight per feature of :data:`FEATURES`.
        bias: The intercept.
        mean: Feature means used for standardising.
        scale: Feature standard deviations used for standardising.
        meta: Where the model came from (corpus, voices, training AUROC).
    """

    temperature: float = 0.02
    weights: tuple[float, ...] = (1.0, 0.0, 0.0, 0.0, 0.0, 0.0)
    bias: float = 0.0
    mean: tuple[float, ...] = (0.0,) * len(FEATURES)
    scale: tuple[float, ...] = (1.0,) * len(FEATURES)
    meta: dict = field(default_factory=dict)

    @classmethod
    def load(cls, path: Path | str = CALIBRATION_FILE, missing_ok: bool | None = None) -> Calibration:
        """Read a calibration file.

        Args:
            path: The file.
            missing_ok: Return the identity model on N-best mass if the file does not exist
                (default: only for the shipped file; a file named in config must exist).

        Raises:
            CalibrationError: The file is missing (unless ``missing_ok``), not JSON, or not a
                model of :data:`FEATURES` (a key missing, a list of the wrong length, a
                non-finite number, a temperature or scale that is not positive), naming the file.
        """
        p = Path(path)
        if missing_ok is None:
            missing_ok = p == CALIBRATION_FILE
        if not p.is_file():
            if missing_ok and not p.exists():
                return cls(meta={"note": f"{p} missing: uncalibrated N-best mass"})
            raise CalibrationError(f"calibration file {p} does not exist" if not p.exists()
                                   else f"calibration file {p} is not a file")
        try:
            d = json.loads(p.read_text())
        except (OSError, UnicodeDecodeError, ValueError) as exc:
            raise CalibrationError(f"calibration file {p} is not readable JSON ({exc})") from None
        if not isinstance(d, dict):
            raise CalibrationError(f"calibration file {p}: a JSON object is needed, not {type(d).__name__}")
        missing = [k for k in ("features", "temperature", "weights", "bias", "mean", "scale") if k not in d]
        if missing:
            raise CalibrationError(f"calibration file {p}: no {', '.join(missing)} (write it with brian speech calibrate)")
        if not isinstance(d["features"], list) or tuple(d["features"]) != FEATURES:
            raise CalibrationError(f"calibration file {p}: features {d['features']} differ from {list(FEATURES)}; refit it")

        def number(key: str, v: object) -> float:
            if isinstance(v, bool) or not isinstance(v, (int, float)) or not math.isfinite(v):
                raise CalibrationError(f"calibration file {p}: {key} must be a finite number, not {v!r}")
            return float(v)

        def vector(key: str) -> tuple[float, ...]:
            v = d[key]
            if not isinstance(v, list) or len(v) != len(FEATURES):
                raise CalibrationError(f"calibration file {p}: {key} must be a list of {len(FEATURES)} numbers")
            return tuple(number(f"{key}[{i}]", x) for i, x in enumerate(v))

        temperature, scale = number("temperature", d["temperature"]), vector("scale")
        if temperature <= 0 or min(scale) <= 0:
            raise CalibrationError(f"calibration file {p}: temperature and scale must be positive")
        meta = d.get("meta", {})
        return cls(temperature, vector("weights"), number("bias", d["bias"]), vector("mean"), scale,
                   meta if isinstance(meta, dict) else {"meta": meta})

    def save(self, path: Path | str = CALIBRATION_FILE) -> None:
        """Write the model as JSON."""
        Path(path).write_text(json.dumps({
            "features": list(FEATURES), "temperature": self.temperature, "weights": list(self.weights),
            "bias": self.bias, "mean": list(self.mean), "scale": list(self.scale), "meta": self.meta,
        }, indent=2) + "\n")

    def probability(self, features: Sequence[float]) -> float:
        """P(right) for one feature vector."""
        z = self.bias + sum(w * (f - m) / s for w, f, m, s in zip(self.weights, features, self.mean, self.scale))
        return 1.0 / (1.0 + math.exp(-max(-50.0, min(50.0, z))))


@dataclass(frozen=True)
class Scored:
    """A hypothesis with its confidences.

    Parameters:
        words: Its words.
        meaning: Its meaning.
        word_confidences: One posterior per word.
        confidence: The confidence chosen in config.
        confidences: Every confidence by name (:data:`CONFIDENCES`).
    """

    words: tuple[str, ...]
    meaning: Meaning
    word_confidences: tuple[float, ...]
    confidence: float
    confidences: dict[str, float]


@dataclass(frozen=True)
class Scoring:
    """The scored result of one speech segment.

    Parameters:
        hypotheses: Distinct meanings, best first by ``confidence`` (empty when rejected).
        rejected: Whether the segment was rejected.
        reason: Why (``no complete grammar path``, ``low confidence``, ``no speech decoded``).
        features: The best path's features (:data:`FEATURES`), when there was one.
    """

    hypotheses: tuple[Scored, ...]
    rejected: bool
    reason: str | None = None
    features: dict[str, float] = field(default_factory=dict)


def meaning_mass(raw: RawResult, temperature: float) -> dict[Meaning | None, float]:
    """N-best probability mass per meaning (``None`` collects partial paths).

    A softmax over the distinct N-best sentences' path scores in which each meaning counts once,
    with its best sentence's score (the Viterbi, or max, approximation of its posterior), so
    that synonyms ("yes", "yeah") do not split it and phrasing variants ("what was at b two",
    "what was under b two", "what card was at b two": the same acoustic evidence for "b" aligned
    with other function words) do not count that evidence again. The best path (``raw.words``,
    the forward Viterbi search's best complete sentence) scores at least as well as the best
    complete sentence of the list: the list is the lattice's own A* ranking, which can put
    another sentence ahead of it or, in noise, lack it (the decoder then adds it with its own
    path score). So the best path's meaning always has the largest mass of the complete
    meanings, and partial paths keep their share.

    Measured on the corpus's test side (two voices, white noise at 20 and 10 dB, 125 accepted
    in-grammar segments): where the lattice's first complete meaning and the best path disagree,
    the best path is right 17 times in 27 and the lattice twice; summing the mass over phrasing
    variants, and ranking by it, put a wrong meaning first 8 more times.
    """
    if not raw.nbest:
        return {raw.meaning: 1.0}
    scored = [(c.meaning, c.words, c.log_score) for c in raw.nbest]
    best_complete = max((sc for m, _, sc in scored if m is not None), default=None)
    if raw.meaning is not None and best_complete is not None:
        if raw.words not in {w for _, w, _ in scored}:
            scored.append((raw.meaning, raw.words, best_complete))
        scored = [(m, w, max(sc, best_complete) if w == raw.words else sc) for m, w, sc in scored]
    top = max(sc for _, _, sc in scored)
    mass: dict[Meaning | None, float] = {}
    for m, _, sc in scored:
        mass[m] = max(mass.get(m, 0.0), math.exp((sc - top) / temperature))
    total = sum(mass.values())
    return {m: v / total for m, v in mass.items()}


def features(raw: RawResult, temperature: float) -> list[float]:
    """The calibration features of a result whose best path is a complete sentence."""
    posts = [s.posterior for s in raw.segments] or [0.0]
    frames = sum(max(1.0, (s.end_s - s.start_s) * 100) for s in raw.segments) or 1.0
    acoustic = sum(s.log_acoustic for s in raw.segments) / frames
    p = min(1 - 1e-6, max(1e-6, meaning_mass(raw, temperature).get(raw.meaning, 0.0)))
    slots = dict(raw.meaning.slots) if raw.meaning is not None else {}
    return [math.log(p / (1 - p)), acoustic, float(np.mean(posts)), float(min(posts)),
            float("cell" in slots), float("card" in slots)]


def score(raw: RawResult, language: Language, calibration: Calibration, use: str = "calibrated",
          reject_below: float = 0.0, n_best: int = 3) -> Scoring:
    """Score a raw result: reject it, or rank its meanings with confidences.

    Args:
        raw: The decoder's result.
        language: For the words of alternative meanings.
        calibration: The calibrated model.
        use: Which confidence goes in ``confidence`` (one of :data:`CONFIDENCES`).
        reject_below: Reject when the calibrated confidence is below this.
        n_best: Most hypotheses kept.
    """
    if not raw.words:
        return Scoring((), True, "no speech decoded")
    if raw.meaning is None:
        return Scoring((), True, "no complete grammar path")
    f = features(raw, calibration.temperature)
    named = dict(zip(FEATURES, f))
    mass = meaning_mass(raw, calibration.temperature)
    p_best = calibration.probability(f)
    posts = tuple(s.posterior for s in raw.segments)
    conf = {"calibrated": p_best, "nbest": mass.get(raw.meaning, 0.0), "word_mean": float(np.mean(posts))}
    if p_best < reject_below:
        return Scoring((), True, f"low confidence ({p_best:.2f} < {reject_below:.2f})", named)
    out = [Scored(raw.words, raw.meaning, posts, conf[use], conf)]
    rest = sum(v for m, v in mass.items() if m is not None and m != raw.meaning)
    seen = {raw.meaning}
    # the other meanings by their N-best mass, each with its best-scoring sentence's words
    for c in sorted(raw.nbest, key=lambda c: -mass.get(c.meaning, 0.0)):
        if c.meaning is None or c.meaning in seen:
            continue
        seen.add(c.meaning)
        share = mass[c.meaning] / rest if rest > 0 else 0.0
        alt = {"calibrated": (1 - p_best) * share, "nbest": mass[c.meaning], "word_mean": (1 - conf["word_mean"]) * share}
        # An alternative's calibrated or word-mean figure is what the decoded meaning leaves,
        # shared out: not an estimate of its own, so it never ranks above the decoded meaning
        # (a lone alternative to a decode at 0.25 would get 0.75 and be acted on unconfirmed).
        alt = {k: min(v, conf[k]) for k, v in alt.items()}
        out.append(Scored(c.words, c.meaning, tuple(alt[use] for _ in c.words), alt[use], alt))
    # best first by the confidence published; the sort is stable, so on a tie (an alternative
    # at the cap) the decoded meaning stays first
    out.sort(key=lambda h: -h.confidence)
    return Scoring(tuple(out[:max(1, n_best)]), False, None, named)
