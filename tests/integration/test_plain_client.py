"""Any Zenoh client with only msgpack can read every message: checked with a client of none of our code."""

from __future__ import annotations

import json
import subprocess
import sys
import textwrap

from common import topics
from common.messages.deliberation import GameRequest

PLAIN_CLIENT = textwrap.dedent(
    """
    import json, queue, sys, time
    import msgpack, zenoh
    endpoints, robot, want = json.loads(sys.argv[1]), sys.argv[2], set(json.loads(sys.argv[3]))
    c = zenoh.Config()
    c.insert_json5("mode", '"peer"')
    c.insert_json5("connect/endpoints", json.dumps(endpoints))
    c.insert_json5("listen/endpoints", "[]")  # a client: nothing to listen on, nothing to gossip
    c.insert_json5("scouting/multicast/enabled", "false")
    kinds, errors = {}, []
    with zenoh.open(c) as s:
        alive = [str(r.ok.key_expr) for r in s.liveliness().get(f"brian/{robot}/alive/*", timeout=2) if r.ok]
        received = queue.SimpleQueue()
        sub = s.declare_subscriber(f"brian/{robot}/**", received.put)
        print("ready", flush=True)
        deadline = time.monotonic() + 60
        while not want <= set(kinds) and time.monotonic() < deadline:
            try:
                sample = received.get(timeout=max(0.0, deadline - time.monotonic()))
            except queue.Empty:
                break
            try:
                env = msgpack.unpackb(sample.payload.to_bytes())
                assert set(env) == {"kind", "v", "src", "seq", "ts_ns", "corr", "data"}
                kinds.setdefault(env["kind"], str(sample.key_expr))
            except Exception as exc:
                errors.append(repr(exc))
        status = [json.loads(r.ok.payload.to_string()) for r in
                  s.get(f"brian/{robot}/deliberation/q/status?format=json", timeout=2) if r.ok]
    ours = sorted(m for m in sys.modules if m.split(".")[0] in ("common", "services", "tests"))
    print(json.dumps({"alive": alive, "kinds": kinds, "errors": errors, "status": status, "ours": ours}))
    """
)


def test_a_plain_zenoh_client_with_only_msgpack_reads_every_stream(system_factory, tmp_path) -> None:
    system = system_factory().start()
    endpoints = json.dumps([system.network.endpoint(s) for s in topics.SERVICES])
    wanted = {
        "sim.board", "sim.person_act", "sim.heart_rate", "vision.board", "vision.card_event",
        "physio.heart_rate", "deliberation.game", "deliberation.behaviour", "deliberation.decision",
        "actuation.action",
    }
    proc = subprocess.Popen(
        [sys.executable, "-I", "-c", PLAIN_CLIENT, endpoints, system.robot, json.dumps(sorted(wanted))],
        stdout=subprocess.PIPE, stderr=subprocess.PIPE, cwd=tmp_path, text=True,
    )
    # The client subscribes before the game starts: it must see the first game's messages.
    assert proc.stdout.readline().strip() == "ready"
    system.bus.query(topics.DELIB_GAME_Q, system.robot, GameRequest(op="start", user_id="bob"))
    out, err = proc.communicate(timeout=90)
    assert proc.returncode == 0, err
    result = json.loads(out.strip().splitlines()[-1])
    assert result["ours"] == []
    assert not result["errors"]
    assert len(result["alive"]) == len(topics.SERVICES)
    assert wanted <= set(result["kinds"]), wanted - set(result["kinds"])
    assert result["status"] and result["status"][0]["service"] == "deliberation"
