"""Runs services as supervised child processes on this host.

Each child is ``python -m services.<name>`` in its own session (so a terminal's Ctrl-C reaches
only the supervisor, which then stops the children in order).

Restart policy (``brian up``): a child that dies unexpectedly is restarted, no sooner than
:meth:`Supervisor.backoff` seconds after its last start (0.5 s, doubling, at most 5 s). A child
that ran at least ``healthy_after_s`` (30 s) before it died had a healthy run: its count of
restarts goes back to 0. After ``max_restarts`` (5) restarts in a row that each died sooner, the
supervisor gives up on it: :meth:`Supervisor.wait` stops every other child and raises
``SystemExit(EXIT_GAVE_UP)``, so ``brian up`` exits non-zero and systemd (``Restart=always``)
starts the whole host again. A robot that boots long before the edge router therefore keeps
retrying (each client exits after ``network.connect_timeout_ms``) instead of idling with no
children.
"""

from __future__ import annotations

import logging
import os
import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable
from dataclasses import dataclass, field
from pathlib import Path

log = logging.getLogger(__name__)

EXIT_GAVE_UP = 3
"""The exit code of ``brian up`` when it gave up on a service (see :class:`GaveUp`)."""


class GaveUp(SystemExit):
    """Raised by :meth:`Supervisor.wait` after it gave up on a child and stopped the others.

    A ``SystemExit`` so that a command that does not catch it (``brian up``) exits with
    :data:`EXIT_GAVE_UP` and its service manager restarts it.
    """


def service_command(name: str) -> list[str]:
    """The command line of service ``name``: ``python -m services.<name>``."""
    return [sys.executable, "-m", f"services.{name}"]


@dataclass
class Child:
    """One supervised process.

    Attributes:
        restarts: Restarts in the current run of quick deaths (a healthy run resets it).
        exited_at: When the watcher saw the current process dead (None: running or restarted).
        given_up: The supervisor stopped restarting it (``max_restarts`` quick deaths in a row).
    """

    name: str
    proc: subprocess.Popen[bytes] | None = None
    restarts: int = 0
    started_at: float = 0.0
    exited_at: float | None = None
    log_path: Path | None = None
    exit_code: int | None = None
    given_up: bool = False


@dataclass
class Supervisor:
    """Starts, watches, restarts and stops a set of services.

    Attributes:
        services: Service names to run.
        env: Extra environment for every child (profile, overrides).
        log_dir: Each child's stdout and stderr go to ``<log_dir>/<name>.log`` (None: inherit).
        restart: Restart children that die unexpectedly.
        max_restarts: Give up on a child after this many restarts in a row, each of which died
            within ``healthy_after_s`` of its start.
        healthy_after_s: A child that ran at least this long before it died had a healthy run:
            its restart count is reset to 0 (longer than ``network.connect_timeout_ms``, so a
            client that never finds its router does not count as healthy).
        backoff_s: The least time between a child's start and its first restart; it doubles
            with each further restart in a row (see :meth:`backoff`).
        backoff_max_s: The cap of that back-off.
        poll_s: How often the watcher looks at the children.
        command: A service name's command line (tests run small scripts instead).
        clock: The monotonic clock the policy uses (tests move a fake one).
        children: The children by name (after :meth:`start`).
        sweeps: How many times the watcher has looked at the children (tests wait on it).
    """

    services: list[str]
    env: dict[str, str] = field(default_factory=dict)
    log_dir: Path | None = None
    restart: bool = True
    max_restarts: int = 5
    healthy_after_s: float = 30.0
    backoff_s: float = 0.5
    backoff_max_s: float = 5.0
    poll_s: float = 0.2
    command: Callable[[str], list[str]] = service_command
    clock: Callable[[], float] = time.monotonic
    children: dict[str, Child] = field(default_factory=dict)
    sweeps: int = 0
    _stopping: threading.Event = field(default_factory=threading.Event)
    _gave_up: threading.Event = field(default_factory=threading.Event)
    _lock: threading.Lock = field(default_factory=threading.Lock)
    _watcher: threading.Thread | None = None

    def start(self) -> None:
        """Start every service, then the watcher thread."""
        for name in self.services:
            self.children[name] = Child(name)
            self._spawn(self.children[name])
        self._watcher = threading.Thread(target=self._watch, name="supervisor", daemon=True)
        self._watcher.start()

    def backoff(self, restarts: int) -> float:
        """The least time from a child's last start to its next restart, after ``restarts``
        restarts in a row: ``backoff_s * 2**restarts``, at most ``backoff_max_s``."""
        return min(self.backoff_max_s, self.backoff_s * 2 ** min(restarts, 32))

    def _spawn(self, child: Child) -> None:
        env = {**os.environ, **self.env, "PYTHONUNBUFFERED": "1"}
        out = None
        if self.log_dir is not None:
            self.log_dir.mkdir(parents=True, exist_ok=True)
            child.log_path = self.log_dir / f"{child.name}.log"
            out = open(child.log_path, "ab")  # noqa: SIM115 - handed to the child, closed with it
        child.proc = subprocess.Popen(
            self.command(child.name),
            env=env,
            stdout=out,
            stderr=subprocess.STDOUT if out else None,
            stdin=subprocess.DEVNULL,
            start_new_session=True,
        )
        if out is not None:
            out.close()
        child.started_at, child.exited_at = self.clock(), None
        log.info("started %s (pid %d)", child.name, child.proc.pid)

    def _watch(self) -> None:
        while not self._stopping.wait(self.poll_s):
            with self._lock:
                for child in self.children.values():
                    self._look_at(child)
                self.sweeps += 1

    def _look_at(self, child: Child) -> None:
        if child.proc is None or child.proc.poll() is None:
            return
        code, now = child.proc.returncode, self.clock()
        if child.exited_at is None:  # just seen dead
            child.exited_at = now
            ran = now - child.started_at
            if ran >= self.healthy_after_s:
                child.restarts = 0
            if not self.restart:
                log.error("%s exited with %s; not restarting", child.name, code)
                child.exit_code, child.proc = code, None
                return
            if child.restarts >= self.max_restarts:
                log.error("%s exited with %s; it died %d times in a row within %.0f s of starting: giving up "
                          "(brian up stops with exit code %d, for its service manager to start it again)",
                          child.name, code, child.restarts + 1, self.healthy_after_s, EXIT_GAVE_UP)
                child.exit_code, child.proc, child.given_up = code, None, True
                self._gave_up.set()
                return
            log.warning("%s exited with %s after %.1f s; restarting it in %.1f s", child.name, code, ran,
                        max(0.0, child.started_at + self.backoff(child.restarts) - now))
        if now - child.started_at < self.backoff(child.restarts):
            return
        child.restarts += 1
        log.warning("restarting %s (restart %d in a row)", child.name, child.restarts)
        self._spawn(child)

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to one child (tests use it to simulate a crash)."""
        proc = self.children[name].proc
        if proc is not None and proc.poll() is None:
            os.kill(proc.pid, sig)

    def pid(self, name: str) -> int | None:
        """The current pid of ``name``."""
        proc = self.children[name].proc
        return proc.pid if proc is not None else None

    def stop(self, timeout: float = 8.0) -> dict[str, int | None]:
        """SIGTERM every child, wait up to ``timeout`` s, SIGKILL stragglers; return exit codes."""
        self._stopping.set()
        if self._watcher is not None:
            self._watcher.join(timeout=2.0)
        with self._lock:
            procs = {n: c.proc for n, c in self.children.items() if c.proc is not None}
        for p in procs.values():
            if p.poll() is None:
                p.send_signal(signal.SIGTERM)
        deadline = time.monotonic() + timeout
        codes: dict[str, int | None] = {n: c.exit_code for n, c in self.children.items() if c.proc is None}
        for name, p in procs.items():
            try:
                codes[name] = p.wait(max(0.0, deadline - time.monotonic()))
            except subprocess.TimeoutExpired:
                log.error("%s did not stop in %.0f s; killing it", name, timeout)
                p.kill()
                codes[name] = p.wait()
        return codes

    def wait(self) -> None:
        """Block until :meth:`stop` is called from elsewhere (a signal handler), or until the
        supervisor gives up on a child.

        Raises:
            GaveUp: A child was given up on (``max_restarts`` quick deaths in a row); every
                other child has been stopped. Its code is :data:`EXIT_GAVE_UP`.
        """
        while not self._stopping.is_set():
            if self._gave_up.wait(0.5):
                names = [c.name for c in self.children.values() if c.given_up]
                codes = self.stop()
                log.error("gave up on %s; stopped the rest (exit codes %s)", ", ".join(names), codes)
                raise GaveUp(EXIT_GAVE_UP)
