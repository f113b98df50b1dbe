"""``benchmarks.learning.sweep`` with every training run replaced by a constant curve, so that a
test can check the sweep's rule (who goes to pass 2, what is chosen) in milliseconds."""

from __future__ import annotations

from collections.abc import Callable, Sequence
from typing import Any

import pytest

from benchmarks import learning
from services.deliberation.training import Curve, LearnerSettings


def run_fake_sweep(monkeypatch: pytest.MonkeyPatch, score: Callable[[LearnerSettings, int], float],
                   grid_of: Any, incumbents: Callable[[Any], Sequence[LearnerSettings]]) -> dict[str, Any]:
    """Both passes of the sweep over ``grid_of`` for both learners, each run's final return being
    ``score(settings, tuning seed)``."""

    def fake_run(spec: learning.RunSpec) -> learning.RunResult:
        value = score(spec.settings, spec.seed)
        curve = Curve(spec.algorithm, spec.seed, spec.settings, episodes=[0, 1], returns=[value, value],
                      entries=[1, 1])
        return learning.RunResult(spec, curve, None, 0.0)

    monkeypatch.setattr(learning, "run_one", fake_run)
    return learning.sweep(learning.Plan(), None, lambda _: None, ("maxq", "flat"), grid_of, incumbents)
