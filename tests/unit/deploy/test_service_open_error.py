"""A service that cannot open its Zenoh session says so in one line and exits 1 (no traceback)."""

from __future__ import annotations

import os
import subprocess
import sys

from services.cli.ports import free_base_port


def test_a_client_that_finds_no_router_names_it_in_one_line_and_exits_1(tmp_path) -> None:
    port = free_base_port(count=1)  # nothing listens there
    env = {**os.environ, "BRIAN_PROFILE": "test", "BRIAN_NETWORK__LAYOUT": "router",
           "BRIAN_NETWORK__ROUTER": f'["tcp/127.0.0.1:{port}"]', "BRIAN_NETWORK__CONNECT_TIMEOUT_MS": "500",
           "BRIAN_COMMON__DATA_DIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-m", "services.physio"], env=env, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 1
    assert f"cannot open its Zenoh session (client, connecting to tcp/127.0.0.1:{port} within 500 ms)" in done.stderr
    assert "Traceback" not in done.stderr


def test_a_bad_setting_is_one_line_naming_it_and_exit_2(tmp_path) -> None:
    env = {**os.environ, "BRIAN_PROFILE": "test", "BRIAN_NETWORK__CONNECT_TIMEOUT_MS": "300",
           "BRIAN_COMMON__DATA_DIR": str(tmp_path)}
    done = subprocess.run([sys.executable, "-m", "services.physio"], env=env, capture_output=True, text=True,
                          timeout=60)
    assert done.returncode == 2
    assert "network.connect_timeout_ms" in done.stderr and "Traceback" not in done.stderr
