"""The supervisor's restart policy: back-off, a count that a healthy run resets, and giving up
loudly (``wait`` raises ``SystemExit`` with a non-zero code, so ``brian up`` exits and systemd's
``Restart=always`` starts it again).

The children are tiny Python processes (``command``), not services; the clock is a fake one the
test moves, so nothing here sleeps: every wait is on a predicate with a bounded timeout.
"""

from __future__ import annotations

import signal
import sys
import threading
import time
from collections.abc import Callable
from pathlib import Path

from services.cli.supervisor import EXIT_GAVE_UP, Supervisor

FAILS = [sys.executable, "-c", "raise SystemExit(1)"]
BLOCKS = [sys.executable, "-c", "import signal; signal.pause()"]


class FakeClock:
    def __init__(self) -> None:
        self.now = 1000.0

    def __call__(self) -> float:
        return self.now


def wait_for(pred: Callable[[], bool], timeout: float = 20.0, what: str = "") -> None:
    end = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > end:
            raise AssertionError(f"timed out waiting for {what}")
        threading.Event().wait(0.01)


def _supervisor(tmp_path: Path, argv: list[str], **kw: object) -> Supervisor:
    return Supervisor(["physio"], log_dir=tmp_path, command=lambda _name: list(argv), poll_s=0.01, **kw)  # type: ignore[arg-type]


def test_back_off_doubles_from_its_start_and_is_capped() -> None:
    sup = Supervisor([], backoff_s=0.5, backoff_max_s=5.0)
    assert [sup.backoff(n) for n in range(7)] == [0.5, 1.0, 2.0, 4.0, 5.0, 5.0, 5.0]


def _wait(sup: Supervisor, timeout: float = 20.0) -> BaseException | None:
    """Run ``sup.wait()`` in a thread; what it raised (None: it returned), or fail if it still runs."""
    raised: list[BaseException] = []

    def waiter() -> None:
        try:
            sup.wait()
        except BaseException as exc:  # noqa: BLE001 - the test looks at what came out
            raised.append(exc)

    t = threading.Thread(target=waiter, daemon=True)
    t.start()
    t.join(timeout=timeout)
    if t.is_alive():
        sup.stop(timeout=5)
        raise AssertionError("wait() kept running after a child was given up on")
    return raised[0] if raised else None


def test_a_child_that_keeps_failing_is_given_up_and_wait_exits_non_zero(tmp_path: Path) -> None:
    sup = _supervisor(tmp_path, FAILS, max_restarts=2, backoff_s=0.0)
    sup.start()
    try:
        exc = _wait(sup)
        assert isinstance(exc, SystemExit), exc
        assert exc.code == EXIT_GAVE_UP != 0
        child = sup.children["physio"]
        assert child.given_up and child.restarts == 2 and child.exit_code == 1
    finally:
        sup.stop(timeout=5)


def test_a_given_up_child_stops_the_others_before_wait_exits(tmp_path: Path) -> None:
    argv = {"physio": FAILS, "vision": BLOCKS}
    sup = Supervisor(["physio", "vision"], log_dir=tmp_path, command=lambda n: list(argv[n]), poll_s=0.01,
                     max_restarts=1, backoff_s=0.0)
    sup.start()
    vision = sup.children["vision"].proc
    assert vision is not None
    try:
        exc = _wait(sup)
        assert isinstance(exc, SystemExit) and exc.code == EXIT_GAVE_UP, exc
        assert vision.poll() is not None, "vision still runs after brian up gave up"
    finally:
        sup.stop(timeout=5)


def test_a_healthy_run_resets_the_restart_count(tmp_path: Path) -> None:
    clock = FakeClock()
    sup = _supervisor(tmp_path, BLOCKS, max_restarts=3, backoff_s=0.0, healthy_after_s=30.0, clock=clock)
    sup.start()
    child = sup.children["physio"]
    try:
        for n in (1, 2):  # two quick crashes: the count grows
            old = sup.pid("physio")
            sup.kill("physio", signal.SIGKILL)
            wait_for(lambda: child.restarts == n and sup.pid("physio") not in (None, old), what=f"restart {n}")
        clock.now += 30.0  # this run was a healthy one
        old = sup.pid("physio")
        sup.kill("physio", signal.SIGKILL)
        wait_for(lambda: sup.pid("physio") not in (None, old), what="restart after a healthy run")
        assert child.restarts == 1 and not child.given_up
        # Two more quick crashes are still allowed (3 in a row), without the reset there would be none.
        for n in (2, 3):
            old = sup.pid("physio")
            sup.kill("physio", signal.SIGKILL)
            wait_for(lambda: child.restarts == n and sup.pid("physio") not in (None, old), what=f"restart {n}")
        assert not child.given_up
    finally:
        sup.stop(timeout=5)


def test_a_restart_waits_for_the_back_off_after_the_last_start(tmp_path: Path) -> None:
    clock = FakeClock()
    sup = _supervisor(tmp_path, FAILS, max_restarts=5, backoff_s=10.0, clock=clock)
    sup.start()
    child = sup.children["physio"]
    try:
        wait_for(lambda: child.exited_at is not None, what="the first exit to be seen")
        sweeps = sup.sweeps
        wait_for(lambda: sup.sweeps >= sweeps + 5, what="five more watcher sweeps")
        assert child.restarts == 0, "restarted before its back-off was over"
        clock.now += 10.0
        wait_for(lambda: child.restarts == 1, what="the restart once the back-off is over")
    finally:
        sup.stop(timeout=5)


def test_restart_off_still_just_records_the_exit(tmp_path: Path) -> None:
    sup = _supervisor(tmp_path, FAILS, restart=False)
    sup.start()
    child = sup.children["physio"]
    wait_for(lambda: child.proc is None, what="the exit to be recorded")
    assert child.exit_code == 1 and child.restarts == 0 and not child.given_up
    assert sup.stop(timeout=5) == {"physio": 1}
