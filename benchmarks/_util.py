"""Helpers shared by the benchmarks: statistics, machine info, child processes, a watchdog."""

from __future__ import annotations

import atexit
import datetime as _dt
import importlib.metadata
import json
import math
import os
import platform
import signal
import statistics
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any

REPO_ROOT = Path(__file__).resolve().parent.parent


# -- statistics ----------------------------------------------------------------------------------
def percentile(samples: Sequence[float], q: float) -> float:
    """The nearest-rank ``q``-th percentile (0 < q <= 100) of ``samples``."""
    if not samples:
        return math.nan
    ordered = sorted(samples)
    rank = max(1, math.ceil(q / 100.0 * len(ordered)))
    return ordered[rank - 1]


def summarize_rounds(rounds: Sequence[Sequence[float]]) -> dict[str, float]:
    """Latency figures (ms) from per-round samples in nanoseconds.

    ``p50`` is the median of the per-round medians (robust to one noisy round); ``p90`` and
    ``p99`` are taken over every sample of every round pooled (the tail is the tail).
    """
    pooled = [s for r in rounds for s in r]
    medians = [statistics.median(r) for r in rounds if r]
    ms = 1e-6
    return {
        "p50_ms": statistics.median(medians) * ms,
        "p90_ms": percentile(pooled, 90) * ms,
        "p99_ms": percentile(pooled, 99) * ms,
        "round_p50_min_ms": min(medians) * ms,
        "round_p50_max_ms": max(medians) * ms,
        "samples": len(pooled),
    }


# -- machine -------------------------------------------------------------------------------------
def _cpu_model() -> str:
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.lower().startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "?"


def cpu_idle(sysfs: Path = Path("/sys")) -> dict[str, Any]:
    """How idle CPUs wait (Linux): the cpuidle driver and, under KVM's ``haltpoll`` driver, how
    long a guest CPU polls before halting (None where not readable).

    Latency figures depend on it: a CPU that halts at once (``guest_halt_poll_ns`` 0) is woken
    through the hypervisor, which put about 0.17 ms into every bare query on our 2-core VM
    (``docs/benchmarks.md``, "Session 11").
    """

    def read(rel: str) -> str | None:
        try:
            return (sysfs / rel).read_text().strip()
        except OSError:
            return None

    poll = read("module/haltpoll/parameters/guest_halt_poll_ns")
    return {
        "driver": read("devices/system/cpu/cpuidle/current_driver"),
        "guest_halt_poll_ns": int(poll) if poll is not None and poll.isdigit() else None,
    }


def _version(dist: str) -> str:
    try:
        return importlib.metadata.version(dist)
    except importlib.metadata.PackageNotFoundError:
        return "?"


def machine_info() -> dict[str, Any]:
    """Where and when the figures were taken."""
    try:
        usable = len(os.sched_getaffinity(0))
    except AttributeError:
        usable = os.cpu_count() or 0
    return {
        "date": _dt.datetime.now(_dt.timezone.utc).isoformat(timespec="seconds"),
        "cpu_count": os.cpu_count(),
        "cpus_usable": usable,
        "cpu_model": _cpu_model(),
        "platform": platform.platform(),
        "python": platform.python_version(),
        "zenoh": _version("eclipse-zenoh"),
        "msgpack": _version("msgpack"),
        "msgspec": _version("msgspec"),
        "pydantic": _version("pydantic"),
        "loadavg_1m_start": round(os.getloadavg()[0], 2),
        "cpu_idle": cpu_idle(),
    }


# -- child processes -----------------------------------------------------------------------------
class Children:
    """Child processes started as ``python -m <module> ...``, always ended (SIGTERM, then SIGKILL).

    Each child gets a pipe as stdin and should stop when it reads EOF there (see
    :func:`stop_on_stdin_eof`), so children go away even if this process is SIGKILLed.
    """

    def __init__(self) -> None:
        self._procs: dict[str, subprocess.Popen[bytes]] = {}
        self._lock = threading.Lock()
        atexit.register(self.stop_all)

    def start(self, name: str, module: str, args: Sequence[str]) -> subprocess.Popen[bytes]:
        """Start a child; its environment drops ``BRIAN_*`` so profiles cannot leak in."""
        env = {k: v for k, v in os.environ.items() if not k.startswith("BRIAN_")}
        env["PYTHONUNBUFFERED"] = "1"
        proc = subprocess.Popen(
            [sys.executable, "-m", module, *args],
            stdin=subprocess.PIPE,
            stdout=subprocess.DEVNULL,
            stderr=None,
            env=env,
            cwd=str(REPO_ROOT),
            start_new_session=True,  # a Ctrl-C on the terminal reaches us, and we end them
        )
        with self._lock:
            self._procs[name] = proc
        return proc

    def check_alive(self) -> None:
        """Raise if a child has exited."""
        with self._lock:
            procs = dict(self._procs)
        for name, p in procs.items():
            if p.poll() is not None:
                raise RuntimeError(f"benchmark child {name!r} exited early with code {p.returncode}")

    def stop_all(self, timeout: float = 8.0) -> dict[str, int | None]:
        """SIGTERM every live child, wait up to ``timeout`` s, SIGKILL the rest; return exit codes."""
        with self._lock:
            procs = dict(self._procs)
            self._procs.clear()
        for p in procs.values():
            if p.poll() is None:
                try:
                    p.send_signal(signal.SIGTERM)
                except ProcessLookupError:
                    pass
        deadline = time.monotonic() + timeout
        codes: dict[str, int | None] = {}
        for name, p in procs.items():
            try:
                codes[name] = p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                p.kill()
                codes[name] = p.wait()
            if p.stdin is not None:
                try:
                    p.stdin.close()
                except OSError:
                    pass
        return codes

    def kill_all(self) -> None:
        """SIGKILL every child at once (watchdog path)."""
        with self._lock:
            procs = list(self._procs.values())
        for p in procs:
            if p.poll() is None:
                p.kill()


def stop_on_stdin_eof(stop: Callable[[], None]) -> None:
    """In a child: call ``stop`` when the parent's end of our stdin closes (the parent is gone)."""

    def watch() -> None:
        # os.read on the bare descriptor: a daemon thread blocked inside sys.stdin's buffered
        # reader would hold its lock and abort interpreter shutdown.
        try:
            while os.read(0, 4096):
                pass
        except OSError:
            pass
        stop()

    threading.Thread(target=watch, name="parent-watch", daemon=True).start()


def start_watchdog(seconds: float, on_fire: Callable[[], None], benchmark: str = "") -> threading.Timer:
    """Abort the whole run if it overruns: ``on_fire`` ends the children, then the process exits."""

    def fire() -> None:
        print(f"benchmark: watchdog fired after {seconds:.0f} s; aborting", file=sys.stderr, flush=True)
        try:
            on_fire()
        finally:
            print(json.dumps({"benchmark": benchmark, "error": f"watchdog fired after {seconds:.0f} s"}), flush=True)
            os._exit(3)

    t = threading.Timer(seconds, fire)
    t.daemon = True
    t.start()
    return t


def wait_until(predicate: Callable[[], bool], timeout: float, what: str, check: Callable[[], None] | None = None,
               period: float = 0.05) -> None:
    """Poll ``predicate`` until it is true; raise TimeoutError naming ``what`` after ``timeout`` s."""
    deadline = time.monotonic() + timeout
    while True:
        if check is not None:
            check()
        if predicate():
            return
        if time.monotonic() >= deadline:
            raise TimeoutError(f"{what} not ready after {timeout:.0f} s")
        time.sleep(period)
