"""Robot and edge PC as two hosts on one machine: network namespaces joined by a veth pair.

:class:`Hosts` makes the namespaces (root only), runs processes in them and cuts or restores the
link; :func:`start_two_hosts` starts the router layout exactly as docs/deployment.md describes it
(mutual TLS, the ACL on); :class:`Observer` is an ``operator`` session inside a namespace
(``tests/harness/observer.py``) whose reports the test waits on. Traffic never leaves the two
namespaces.
"""

from __future__ import annotations

import json
import os
import shutil
import signal
import subprocess
import sys
import threading
import uuid
from collections.abc import Callable
from dataclasses import dataclass, field
from datetime import datetime
from pathlib import Path
from typing import Any

import pytest

from tests.harness import wait_on

ROOT = Path(__file__).resolve().parents[2]
BRIAN = [sys.executable, "-m", "services.cli.main"]
EDGE_IP, ROBOT_IP = "10.213.0.1", "10.213.0.2"
EDGE_SERVICES = ("deliberation",)
ROBOT_SERVICES = ("vision", "speech", "physio", "actuation", "sim")


def need_root() -> None:
    """Skip the calling test unless it can make network namespaces."""
    if os.geteuid() != 0:
        pytest.skip("the two-host tests make network namespaces: run as root (CI does)")
    if shutil.which("ip") is None:
        pytest.skip("the two-host tests need iproute2's ip command")


def ip(*args: str) -> None:
    """Run ``ip ARGS`` (raises on failure)."""
    subprocess.run(["ip", *args], check=True, capture_output=True, timeout=10)


def tls_env(certs: Path) -> dict[str, str]:
    """``BRIAN_NETWORK__TLS`` for the certificates ``brian certs`` wrote to ``certs``."""
    return {"BRIAN_NETWORK__TLS": json.dumps({"ca": str(certs / "ca.pem"), "cert": str(certs / "{name}.pem"),
                                              "key": str(certs / "{name}.key")})}


class Hosts:
    """Two namespaces (edge, robot) and a veth pair, with unique names; deleted on close."""

    def __init__(self) -> None:
        tag = uuid.uuid4().hex[:6]
        self.edge, self.robot = f"bre{tag}", f"brr{tag}"
        self.veth_e, self.veth_r = f"ve{tag}", f"vr{tag}"
        self.edge_ip, self.robot_ip = EDGE_IP, ROBOT_IP
        self.procs: list[subprocess.Popen] = []

    def up(self) -> Hosts:
        """Make the namespaces and the link."""
        ip("netns", "add", self.edge)
        ip("netns", "add", self.robot)
        ip("link", "add", self.veth_e, "type", "veth", "peer", "name", self.veth_r)
        ip("link", "set", self.veth_e, "netns", self.edge)
        ip("link", "set", self.veth_r, "netns", self.robot)
        ip("-n", self.edge, "addr", "add", f"{self.edge_ip}/24", "dev", self.veth_e)
        ip("-n", self.robot, "addr", "add", f"{self.robot_ip}/24", "dev", self.veth_r)
        for ns, dev in ((self.edge, self.veth_e), (self.robot, self.veth_r)):
            ip("-n", ns, "link", "set", dev, "up")
            ip("-n", ns, "link", "set", "lo", "up")
        return self

    def link(self, up: bool) -> None:
        """Bring the edge end of the veth up or down (down: a silent cut for both sides)."""
        ip("-n", self.edge, "link", "set", self.veth_e, "up" if up else "down")

    def spawn(self, ns: str, args: list[str], env: dict[str, str], log: Path, pipe: bool = False) -> subprocess.Popen:
        """Run ``args`` in namespace ``ns`` (its own session), output appended to ``log``
        (``pipe``: stdin and stdout are text pipes to this process, only stderr goes to ``log``)."""
        out = open(log, "ab")  # noqa: SIM115 - closed with the process
        if pipe:
            popen: dict[str, Any] = {"stdin": subprocess.PIPE, "stdout": subprocess.PIPE, "stderr": out,
                                     "text": True, "bufsize": 1}
        else:
            popen = {"stdin": subprocess.DEVNULL, "stdout": out, "stderr": subprocess.STDOUT}
        p = subprocess.Popen(["ip", "netns", "exec", ns, *args], env={**os.environ, **env}, cwd=ROOT,
                             start_new_session=True, **popen)
        out.close()
        self.procs.append(p)
        return p

    def stop(self, p: subprocess.Popen, timeout: float = 10.0) -> int:
        """SIGTERM ``p``, SIGKILL its group after ``timeout``; return its exit code."""
        if p.poll() is None:
            p.send_signal(signal.SIGTERM)
        try:
            return p.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(p.pid, signal.SIGKILL)
            return p.wait(5)

    def close(self) -> None:
        """Stop everything started here, kill anything left in the namespaces, delete them."""
        for p in reversed(self.procs):
            self.stop(p)
        for ns in (self.edge, self.robot):
            leftover = subprocess.run(["ip", "netns", "pids", ns], capture_output=True, text=True).stdout.split()
            for pid in leftover:
                try:
                    os.kill(int(pid), signal.SIGKILL)
                except (ProcessLookupError, ValueError):
                    pass
            subprocess.run(["ip", "netns", "del", ns], capture_output=True, timeout=10)


@pytest.fixture
def hosts():
    """Two fresh namespaces for one test; gone afterwards (checked)."""
    need_root()
    h = Hosts()
    try:
        try:
            h.up()
        except subprocess.CalledProcessError as exc:
            pytest.skip(f"cannot make network namespaces here ({' '.join(exc.cmd)}: {exc.stderr.decode().strip()})")
        yield h
    finally:
        h.close()
        remaining = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
        assert h.edge not in remaining and h.robot not in remaining


@pytest.fixture(scope="module")
def certs(tmp_path_factory) -> Path:
    """A CA and every process's certificate, the router's naming the edge address."""
    from services.cli.certs import make_certs

    out = tmp_path_factory.mktemp("certs")
    make_certs(out, sans=[EDGE_IP])
    return out


@pytest.fixture
def loopback_router(certs: Path):
    """``brian router`` (mutual TLS, the generated ACL on) on a free 127.0.0.1 port, in a thread;
    yields the clients' network settings."""
    import threading

    from common.config import NetworkSettings, ServiceConfig, TlsSettings
    from services.cli.ports import free_base_port
    from services.cli.router import run_router

    port = free_base_port(count=1)
    net = NetworkSettings(layout="router", router=[f"tls/127.0.0.1:{port}"], connect_timeout_ms=1500,
                          tls=TlsSettings(ca=certs / "ca.pem", cert=str(certs / "{name}.pem"),
                                          key=str(certs / "{name}.key")))
    assert "access_control" in net.for_router().extra
    ready, stop = threading.Event(), threading.Event()
    t = threading.Thread(target=run_router, args=(ServiceConfig(network=net), ready, stop), daemon=True)
    t.start()
    assert ready.wait(10)
    yield net
    stop.set()
    t.join(10)


@dataclass
class TwoHosts:
    """The running router layout: what :func:`start_two_hosts` started and where its logs go."""

    hosts: Hosts
    env: dict[str, str]
    logs: Path
    endpoint: str
    router: subprocess.Popen | None = None

    def start_router(self) -> subprocess.Popen:
        """Start (again) ``brian router`` in the edge namespace."""
        self.router = self.hosts.spawn(self.hosts.edge, [*BRIAN, "router"], self.env, self.logs / "router.log")
        return self.router

    def observer(self, *record: str) -> Observer:
        """An ``operator`` session in the edge namespace recording the catalogue topics ``record``."""
        return Observer(self.hosts, self.hosts.edge, self.env, record, self.logs / "observer.log")

    def log(self, name: str) -> str:
        """A log file's text (``router``, ``edge``, ``robot`` or ``robot/<service>``...)."""
        path = self.logs / f"{name}.log"
        return path.read_text(errors="replace") if path.exists() else ""

    def tails(self, n: int = 3000) -> str:
        """The end of every log, for failure messages."""
        return "\n".join(f"--- {p.relative_to(self.logs)}\n{p.read_text(errors='replace')[-n:]}"
                         for p in sorted(self.logs.rglob("*.log")))


def start_two_hosts(hosts: Hosts, certs: Path, tmp: Path, robot: str,
                    extra_env: dict[str, str] | None = None) -> TwoHosts:
    """Edge: ``brian router`` and ``brian up --services deliberation``; robot: ``brian up`` of the
    other services with ``--connect tls/EDGE:7447``. Returns at once (nothing is waited on)."""
    endpoint = f"tls/{hosts.edge_ip}:7447"
    env = {"BRIAN_PROFILE": "test", "BRIAN_COMMON__ROBOT": robot, "BRIAN_COMMON__DATA_DIR": str(tmp / "data"),
           "BRIAN_NETWORK__LAYOUT": "router", "BRIAN_NETWORK__ROUTER": json.dumps([endpoint]), **tls_env(certs),
           **(extra_env or {})}
    logs = tmp / "logs"
    logs.mkdir(parents=True, exist_ok=True)
    two = TwoHosts(hosts, env, logs, endpoint)
    two.start_router()
    hosts.spawn(hosts.edge, [*BRIAN, "up", "--services", ",".join(EDGE_SERVICES), "--log-dir", str(logs / "edge")],
                env, logs / "edge.log")
    robot_env = {k: v for k, v in env.items() if k not in ("BRIAN_NETWORK__LAYOUT", "BRIAN_NETWORK__ROUTER")}
    hosts.spawn(hosts.robot, [*BRIAN, "up", "--services", ",".join(ROBOT_SERVICES), "--connect", endpoint,
                              "--log-dir", str(logs / "robot")], robot_env, logs / "robot.log")
    return two


@dataclass
class Event:
    """One line an observer reported."""

    ev: str
    t: float
    raw: dict[str, Any] = field(repr=False)


class Observer:
    """Runs ``tests.harness.observer`` in a namespace and keeps what it reports.

    ``alive`` is the set of services whose tokens the observer sees now; :meth:`wait_for` waits
    on a predicate re-checked on every report, always bounded.
    """

    def __init__(self, hosts: Hosts, ns: str, env: dict[str, str], record: tuple[str, ...], log: Path) -> None:
        self.events: list[Event] = []
        self.alive: set[str] = set()
        self._cond = threading.Condition()
        self._replies: dict[int, dict[str, Any]] = {}
        self._next_id = 0
        self._proc = hosts.spawn(ns, [sys.executable, "-m", "tests.harness.observer", *record], env, log, pipe=True)
        self._copy = log.with_suffix(".jsonl")
        self._reader = threading.Thread(target=self._read, name="observer-reader", daemon=True)
        self._reader.start()
        self.wait_for(lambda: any(e.ev == "ready" for e in self.events), 30, "the observer's session")

    def _read(self) -> None:
        with open(self._copy, "a") as copy:  # every report kept on disk, for a failure's post-mortem
            for line in self._proc.stdout:
                copy.write(line)
                self._take(line)
        with self._cond:
            self._cond.notify_all()

    def _take(self, line: str) -> None:
        try:
            obj = json.loads(line)
        except json.JSONDecodeError:
            return
        with self._cond:
            if obj["ev"] == "reply":
                self._replies[obj["id"]] = obj
            elif obj["ev"] == "alive":
                (self.alive.add if obj["alive"] else self.alive.discard)(obj["service"])
            self.events.append(Event(obj["ev"], obj["t"], obj))
            self._cond.notify_all()

    def wait_for(self, predicate: Callable[[], Any], timeout: float, what: str = "") -> Any:
        """Wait until ``predicate()`` is truthy (re-checked on every report); return its value."""

        def observer_alive() -> None:
            if self._proc.poll() is not None:
                raise AssertionError(f"the observer exited ({self._proc.returncode}) waiting for {what}")

        return wait_on(self._cond, predicate, timeout, what, check=observer_alive)

    def messages(self, key: str, since: float = float("-inf")) -> list[dict[str, Any]]:
        """Data of every message seen on ``<service>/<stream>`` ``key`` at or after ``since``."""
        with self._cond:
            return [e.raw["data"] for e in self.events if e.ev == "msg" and e.raw["key"] == key and e.t >= since]

    def first(self, key: str, match: Callable[[dict], bool] = lambda d: True,
              since: float = float("-inf")) -> Event | None:
        """The first report of a message on ``key`` matching ``match`` at or after ``since``."""
        with self._cond:
            return next((e for e in self.events if e.ev == "msg" and e.raw["key"] == key and e.t >= since
                         and match(e.raw["data"])), None)

    def ask(self, ask: str, timeout: float = 3.0, **fields: Any) -> dict[str, Any]:
        """Send a request (``game``, ``users`` or ``status``) through the observer; return its reply."""
        with self._cond:
            self._next_id += 1
            rid = self._next_id
        self._proc.stdin.write(json.dumps({"id": rid, "ask": ask, "timeout": timeout, **fields}) + "\n")
        self._proc.stdin.flush()
        return self.wait_for(lambda: self._replies.get(rid), timeout + 5, f"the reply to {ask}")

    def close(self) -> int:
        """End the observer (end of stdin); return its exit code."""
        if self._proc.stdin and not self._proc.stdin.closed:
            self._proc.stdin.close()
        try:
            return self._proc.wait(10)
        except subprocess.TimeoutExpired:
            self._proc.kill()
            return self._proc.wait(5)


def log_time(line: str) -> float:
    """The ``time.time()`` of a log line's ``asctime`` (``2026-12-14 01:28:08,123 ...``)."""
    return datetime.strptime(line[:23], "%Y-%m-%d %H:%M:%S,%f").timestamp()
