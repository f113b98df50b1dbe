"""Shared fixtures: the multi-process system factory."""

from __future__ import annotations

from collections.abc import Iterator
from pathlib import Path

import pytest

from tests.harness import System


@pytest.fixture(scope="session", autouse=True)
def _data_home_of_our_own(tmp_path_factory: pytest.TempPathFactory) -> Iterator[None]:
    """Point ``XDG_DATA_HOME`` at a temporary directory for the whole run (child processes too).

    A test that leaves ``common.data_dir`` at its default then writes its learned state, run
    folders and stage-1 policies there, never into the data directory of whoever runs the tests.
    """
    mp = pytest.MonkeyPatch()
    mp.setenv("XDG_DATA_HOME", str(tmp_path_factory.mktemp("xdg-data")))
    yield
    mp.undo()


@pytest.hookimpl(wrapper=True, tryfirst=True)
def pytest_runtest_makereport(item: pytest.Item, call: pytest.CallInfo):
    """Keep each phase's report on the item, so a fixture can tell that its test failed."""
    report = yield
    setattr(item, f"report_{report.when}", report)
    return report


@pytest.fixture
def system_factory(tmp_path: Path, request: pytest.FixtureRequest) -> Iterator:
    """Make :class:`System` instances; every one is stopped at the end of the test.

    When the test fails, each system's account of the run (what it recorded and rejected, the
    tail of every service's log) is printed, so a failure on CI can be read without a rerun.
    """
    made: list[System] = []

    def make(**kwargs) -> System:
        sys_ = System(tmp_path / f"system{len(made)}", **kwargs)
        made.append(sys_)
        return sys_

    yield make
    report = getattr(request.node, "report_call", None)
    for s in made:
        try:
            if report is not None and report.failed:
                print(s.account())
        finally:
            s.stop()


@pytest.fixture(scope="session")
def stage1_policy() -> Path:
    """A stage-1 MAXQ policy trained once with the live defaults (cached under ~/.cache/brian/test).

    The cached file is named by :func:`~services.deliberation.learned.stage1_training_key` (the
    graph, the stage-1 settings, the budget, the seed and the user and error models), so a change
    to any of them trains a new one (about a minute) instead of reusing a stale policy.
    """
    from services.deliberation.learned import LearnedPolicySettings, ensure_stage1

    cache = Path.home() / ".cache" / "brian" / "test"
    _, path = ensure_stage1(LearnedPolicySettings(), cache, seed=0)
    return path


@pytest.fixture
def maxq_env(stage1_policy: Path) -> dict[str, str]:
    """Environment overrides that make deliberation play the learned policy."""
    return {"BRIAN_DELIBERATION__POLICY": "maxq", "BRIAN_DELIBERATION__LEARNED__STAGE1_FILE": str(stage1_policy)}
