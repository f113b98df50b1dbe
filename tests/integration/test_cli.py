"""The ``brian`` command line, run as a user would run it."""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time

from common.bus import ZenohBus
from common.config import NetworkSettings
from common.topics import SERVICES, liveliness_pattern
from services.cli.ports import free_base_port

BRIAN = [sys.executable, "-m", "services.cli.main"]


def _env(port: int) -> dict[str, str]:
    return {**os.environ, "BRIAN_PROFILE": "test", "BRIAN_NETWORK__BASE_PORT": str(port), "BRIAN_COMMON__ROBOT": "cli"}


def _wait_all_alive(bus: ZenohBus, timeout: float = 30.0) -> list[str]:
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        alive = bus.alive(liveliness_pattern("cli"), timeout=0.5)
        if len(alive) == len(SERVICES):
            return alive
    raise AssertionError(f"only {alive} came up")


def test_brian_up_runs_everything_and_ctrl_c_stops_it_all_cleanly(tmp_path) -> None:
    port = free_base_port()
    up = subprocess.Popen([*BRIAN, "up", "--log-dir", str(tmp_path)], env=_env(port), start_new_session=True,
                          stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
    try:
        with ZenohBus("cli-test", NetworkSettings(base_port=port).for_tool()) as bus:
            _wait_all_alive(bus)
            st = subprocess.run([*BRIAN, "status", "--json"], env=_env(port), capture_output=True, text=True, timeout=30)
            assert st.returncode == 0, st.stderr
            rows = json.loads(st.stdout)
            assert sorted(r["service"] for r in rows) == sorted(SERVICES)
            assert all(r["state"] == "active" for r in rows)
            echo = subprocess.run([*BRIAN, "echo", "sim/heart_rate", "--count", "3", "--timeout", "20"],
                                  env=_env(port), capture_output=True, text=True, timeout=40)
            lines = [json.loads(x) for x in echo.stdout.splitlines()]
            assert echo.returncode == 0 and len(lines) == 3
            assert all(x["kind"] == "sim.heart_rate" and x["src"] == "sim" for x in lines)
            up.send_signal(signal.SIGINT)
            out, _ = up.communicate(timeout=30)
            assert up.returncode == 0, out
            assert "stopped" in out
            assert bus.alive(liveliness_pattern("cli"), timeout=1.0) == []
    finally:
        if up.poll() is None:
            os.killpg(up.pid, signal.SIGKILL)
    for name in SERVICES:
        assert f"{name} stopped" in (tmp_path / f"{name}.log").read_text()


def test_brian_demo_plays_a_whole_game_and_exits_zero(tmp_path, stage1_policy) -> None:
    env = {k: v for k, v in os.environ.items() if not k.startswith("BRIAN_")}  # the profile's settings only
    env.update(COLUMNS="200", BRIAN_COMMON__DATA_DIR=str(tmp_path),
               BRIAN_DELIBERATION__LEARNED__STAGE1_FILE=str(stage1_policy))  # played, not trained, here
    demo = subprocess.run([*BRIAN, "demo", "--time-scale", "30", "--seed", "2"], capture_output=True, text=True,
                          timeout=150, env=env)
    assert demo.returncode == 0, demo.stdout[-3000:] + demo.stderr[-3000:]
    out = demo.stdout
    assert "Hi, my name is Brian. I am glad you want to play the memory game with me. Let's start." in out
    assert "Congratulations, you have completed the memory game." in out
    assert "game over (all pairs found)" in out and "all exited cleanly" in out
    assert "user " in out and "robot " in out


def test_brian_run_refuses_an_unknown_service_by_listing_the_valid_ones() -> None:
    res = subprocess.run([*BRIAN, "run", "teleporter"], capture_output=True, text=True, timeout=30)
    assert res.returncode == 2
    assert "valid: vision, speech, physio, deliberation, actuation, sim" in res.stderr


def _processes_on(port: int) -> list[int]:
    """Pids of processes started with ``BRIAN_NETWORK__BASE_PORT=port`` (this demo's services)."""
    marker = f"BRIAN_NETWORK__BASE_PORT={port}".encode()
    pids = []
    for d in os.listdir("/proc"):
        if d.isdigit():
            try:
                with open(f"/proc/{d}/environ", "rb") as f:
                    if marker in f.read().split(b"\0"):
                        pids.append(int(d))
            except OSError:
                pass
    return pids


def test_a_demo_stopped_by_sigterm_stops_its_services_and_the_next_demo_in_that_folder_plays(
        tmp_path, stage1_policy) -> None:
    import re
    import time

    env = {k: v for k, v in os.environ.items() if not k.startswith("BRIAN_")}
    env.update(COLUMNS="200", BRIAN_COMMON__DATA_DIR=str(tmp_path),
               BRIAN_DELIBERATION__LEARNED__STAGE1_FILE=str(stage1_policy))
    logs = tmp_path / "logs"
    args = [*BRIAN, "demo", "--time-scale", "30", "--seed", "2", "--log-dir", str(logs)]
    demo = subprocess.Popen(args, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True, env=env)
    try:
        port, seen = None, []
        deadline = time.monotonic() + 90
        while time.monotonic() < deadline:
            line = demo.stdout.readline()
            if not line:
                break
            seen.append(line)
            m = re.search(r"loopback ports (\d+)-", line)
            port = int(m.group(1)) if m else port
            if "game started" in line:
                break
        assert port is not None and any("game started" in x for x in seen), "".join(seen)
        demo.send_signal(signal.SIGTERM)  # mid-game
        assert demo.wait(timeout=60) == 128 + signal.SIGTERM
        deadline = time.monotonic() + 15
        while _processes_on(port) and time.monotonic() < deadline:
            time.sleep(0.2)  # polling other processes' exit, bounded
        assert _processes_on(port) == []  # no service left playing on its own
    finally:
        if demo.poll() is None:
            demo.kill()
    again = subprocess.run(args, capture_output=True, text=True, timeout=150, env=env)
    assert again.returncode == 0, again.stdout[-3000:]  # not "busy" with the game the first left
    assert "game over (all pairs found)" in again.stdout
