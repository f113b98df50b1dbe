"""``benchmarks.learning.sweep`` with every training run replaced by a constant curve, so that a
test can check the sweep's rule (who goes to pass 2, what is chosen) in milliseconds."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import pytest

from benchmarks import learning
from services.deliberation.training import Curve, EvalResult, LearnerSettings


def fake_runs(monkeypatch: pytest.MonkeyPatch, score: Callable[[LearnerSettings, int], float],
              fresh: Callable[[LearnerSettings, int], float] | None = None,
              specs: list[learning.RunSpec] | None = None,
              converge: Callable[[LearnerSettings], int] | None = None) -> None:
    """Replace every training run: its final return is ``score(settings, learner seed)``, its final
    agent's return on the fresh games ``fresh(settings, learner seed)`` when given, and its curve
    converges at episode ``converge(settings)`` (at 0 when None); every spec is appended to
    ``specs``."""

    def fake_run(spec: learning.RunSpec) -> learning.RunResult:
        if specs is not None:
            specs.append(spec)
        value = score(spec.settings, spec.seed)
        if converge is None:
            episodes = [0, 1]
        else:  # a flat curve whose first point is ``converge(settings)``: converged there
            episodes = [converge(spec.settings) + k for k in range(10)]
        curve = Curve(spec.algorithm, spec.seed, spec.settings, episodes=episodes, returns=[value] * len(episodes),
                      entries=[1] * len(episodes))
        played = None
        if fresh is not None and spec.fresh_seeds:
            f = fresh(spec.settings, spec.seed)
            played = EvalResult(mean_return=f, undesired=0.0, steps=0.0, truncated=0.0,
                                returns=(f,) * len(spec.fresh_seeds))
        return learning.RunResult(spec, curve, None, 0.0, fresh=played)

    monkeypatch.setattr(learning, "run_one", fake_run)


def run_fake_sweep(monkeypatch: pytest.MonkeyPatch, score: Callable[[LearnerSettings, int], float],
                   grid_of: Any, incumbents: Callable[[Any], Sequence[LearnerSettings]] | None,
                   fresh: Callable[[LearnerSettings, int], float] | None = None, by: str = "curve",
                   specs: list[learning.RunSpec] | None = None) -> dict[str, Any]:
    """Both passes of the sweep over ``grid_of`` for both learners, with :func:`fake_runs`;
    ``by`` is the sweep's score."""
    fake_runs(monkeypatch, score, fresh, specs)
    return learning.sweep(learning.Plan(), None, lambda _: None, ("maxq", "flat"), grid_of, incumbents, score=by)
