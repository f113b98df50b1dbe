"""Deliberation figures: policy queries over Zenoh, the per-person store, personalisation, clarification.

``python -m benchmarks.deliberation [--quick] [--personalisation] [--person-seeds N]
[--first-person-seed K] [--relief-signal binary|graded] [--relief-reward R]`` prints a
table and, as its last line, one JSON object (``--personalisation``: only the personalisation
figures, which need no Zenoh process). The policy query goes from this process to a real deliberation process (the learned
policy, a person with stored values); the bare-Zenoh query in the same run goes to a plain
zenoh-python queryable echoing a payload of the same size (``benchmarks.bus``'s raw child).
"""

from __future__ import annotations

import argparse
import json
import os
import random
import statistics
import sys
import tempfile
import time
from pathlib import Path

import msgpack
import zenoh
from rich.console import Console
from rich.table import Table

from benchmarks._util import Children, machine_info, percentile
from benchmarks.bus import raw_config, raw_key
from common import topics
from common.bus import ZenohBus
from common.config import NetworkSettings
from common.messages.base import encode
from common.messages.deliberation import PolicyRequest
from common.messages.system import StatusRequest
from common.topics import liveliness_key
from services.cli.ports import free_base_port
from services.cli.supervisor import Supervisor
from services.deliberation.clarification_eval import evaluate as evaluate_clarification
from services.deliberation.learned import LearnedPolicySettings, ensure_stage1
from services.deliberation.personalisation import PREFERENCES, personalisation_figures
from services.deliberation.store import Entry, UserStore
from services.deliberation.store_bench import measure_user_load

ROBOT = "bench"
def all_states(seed: int = 0) -> list[dict[str, object]]:
    """Every described state the policy answers (6,480), in a seeded order.

    Each query of the run asks a state not asked before, so the policy's cached explanations
    (``MaxQPolicy.explain``) never answer: the figure is the cost of a fresh answer.
    """
    from services.deliberation.task.spaces import HUMAN_ACTS, PRIMITIVES, USER_STATES

    states = [{"last_robot": last, "human_act": act, "face_up": up, "match": m, "answer_known": k, "user_state": u}
              for last in [p.name for p in PRIMITIVES] + ["start"] for act in HUMAN_ACTS for up in (0, 1, 2)
              for m in (0, 1) for k in (0, 1) for u in USER_STATES]
    random.Random(seed).shuffle(states)
    return states


def _wait(pred, timeout: float, what: str) -> None:
    deadline = time.monotonic() + timeout
    while not pred():
        if time.monotonic() > deadline:
            raise RuntimeError(f"timed out waiting for {what}")
        time.sleep(0.05)  # polling another process's readiness, bounded


def policy_queries(tmp: Path, stage1: Path, rounds: int, per_round: int) -> dict[str, float]:
    """Policy query latency to a deliberation process vs a bare Zenoh query, interleaved."""
    store = tmp / "users.sqlite3"
    with UserStore(store) as s:  # a person with their own values, as after a few games
        s.commit_update("bench-person", [Entry("c", "Root", '[1,2,0,true]', "Help", 12.5)], {"games": 3})
    port = free_base_port()
    env = {"BRIAN_PROFILE": "local", "BRIAN_NETWORK__BASE_PORT": str(port), "BRIAN_COMMON__ROBOT": ROBOT,
           "BRIAN_COMMON__DATA_DIR": str(tmp), "BRIAN_DELIBERATION__POLICY": "maxq",
           "BRIAN_DELIBERATION__LEARNED__STAGE1_FILE": str(stage1), "BRIAN_DELIBERATION__STORE_FILE": str(store),
           "BRIAN_COMMON__LOG_LEVEL": "WARNING"}
    sup = Supervisor(["deliberation"], env=env, log_dir=tmp / "logs", restart=False)
    children = Children()
    raw_port = free_base_port(count=1)
    children.start("raw", "benchmarks.bus", ["--child", "raw", "--port", str(raw_port)])
    sup.start()
    try:
        net = NetworkSettings(base_port=port)
        with ZenohBus("bench", net.for_tool()) as bus, \
                zenoh.open(raw_config(connect=[f"tcp/127.0.0.1:{raw_port}"])) as raw:
            _wait(lambda: bus.alive(liveliness_key(ROBOT, "deliberation"), timeout=0.5), 60, "deliberation")
            states = all_states()
            if rounds * per_round + 1 > len(states):
                raise ValueError(f"{rounds * per_round} queries would repeat states (there are {len(states)})")
            reqs = iter([PolicyRequest(user_id="bench-person", state=st) for st in states])
            req = next(reqs)
            payload = encode(req, src="bench", seq=1)
            key = raw_key("q", "callback")
            _wait(lambda: any(r.ok for r in raw.get(key, payload=payload, timeout=1)), 30, "raw queryable")
            ours: list[list[float]] = []
            bare: list[list[float]] = []
            for _ in range(20):
                bus.query(topics.status_queryable("deliberation"), ROBOT, StatusRequest())  # warm-up
            for r in range(rounds):
                for form in (("ours", "raw") if r % 2 == 0 else ("raw", "ours")):
                    samples = []
                    for _ in range(per_round):
                        t = time.perf_counter_ns()
                        if form == "ours":
                            reply = bus.query(topics.DELIB_POLICY_Q, ROBOT, next(reqs))
                        else:
                            reply = next(iter(raw.get(key, payload=payload, timeout=2)))
                            msgpack.unpackb(reply.ok.payload.to_bytes())
                        samples.append((time.perf_counter_ns() - t) / 1e6)
                    (ours if form == "ours" else bare).append(samples)
            check = bus.query(topics.DELIB_POLICY_Q, ROBOT, req)
    finally:
        codes = sup.stop()
        children.stop_all()
    flat_ours = [x for r in ours for x in r]
    p50 = statistics.median(statistics.median(r) for r in ours)
    raw50 = statistics.median(statistics.median(r) for r in bare)
    return {"policy_query_p50_ms": round(p50, 3), "policy_query_p99_ms": round(percentile(flat_ours, 99), 3),
            "raw_query_p50_ms": round(raw50, 3), "policy_overhead_ratio": round(p50 / raw50, 2),
            "policy_reply": {"behaviour": check.behaviour, "personal": check.personal},
            "deliberation_exit": codes.get("deliberation")}


def main(argv: list[str] | None = None) -> int:
    """Run every figure family and print the table and the JSON line."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks.deliberation", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="smaller samples (smoke run)")
    ap.add_argument("--personalisation", action="store_true",
                    help="only the personalisation figures (no Zenoh processes)")
    ap.add_argument("--person-seeds", type=int, default=None, metavar="N",
                    help="simulated people per profile, seeds 1..N (default 10; 3 with --quick)")
    ap.add_argument("--first-person-seed", type=int, default=1, metavar="K",
                    help="personalisation: the first person seed (seeds K..K+N-1)")
    ap.add_argument("--relief-signal", choices=("binary", "graded"), default=None,
                    help="personalisation: stage 2's relief signal (default: the policy's default)")
    ap.add_argument("--relief-reward", type=float, default=None, metavar="R",
                    help="personalisation: stage 2's relief reward (default: the policy's default)")
    args = ap.parse_args(argv)
    console = Console(stderr=True)
    info = machine_info()
    settings = LearnedPolicySettings()
    first = args.first_person_seed
    seeds = list(range(first, first + (args.person_seeds or (3 if args.quick else 10))))
    relief = {k: v for k, v in (("relief_signal", args.relief_signal), ("relief_reward", args.relief_reward))
              if v is not None}
    if args.personalisation:
        _, stage1 = ensure_stage1(settings, Path.home() / ".cache" / "brian" / "bench", seed=0)
        with tempfile.TemporaryDirectory(prefix="brian-bench-delib-") as d:
            pers = _personalisation(console, settings.model_copy(update=relief), stage1, Path(d), seeds, args.quick)
        fig = {**pers, "quick": args.quick, "machine": info}
        _print(fig)
        return 0
    with tempfile.TemporaryDirectory(prefix="brian-bench-delib-") as d:
        tmp = Path(d)
        console.print("stage-1 policy (trained once, cached) ...")
        _, stage1 = ensure_stage1(settings, Path.home() / ".cache" / "brian" / "bench", seed=0)
        console.print("policy queries over Zenoh ...")
        q = policy_queries(tmp, stage1, rounds=4 if args.quick else 10, per_round=100 if args.quick else 300)
        console.print("per-person store with 10,000 people ...")
        load = measure_user_load(tmp / "load.sqlite3", users=1000 if args.quick else 10_000,
                                 samples=300 if args.quick else 2000)
        pers = _personalisation(console, settings.model_copy(update=relief), stage1, tmp, seeds, args.quick)
        console.print("clarification ...")
        clar = evaluate_clarification(500 if args.quick else 4000, seed=0)
    fig = {
        **{k: v for k, v in q.items() if k != "policy_reply"},
        "bytes_per_user": load["bytes_per_user"],
        "users_stored": load["users_stored"],
        "user_load_p50_ms": load["user_load_p50_ms"],
        "user_load_p99_ms": load["user_load_p99_ms"],
        **pers,
        "clarification_blind_wrong": round(clar.blind_wrong, 4),
        "clarification_wrong": round(clar.clarified_wrong, 4),
        "clarification_unserved": round(clar.clarified_unserved, 4),
        "clarification_extra_turns": round(clar.extra_turns_per_request, 3),
        "quick": args.quick,
        "machine": info,
    }
    _print(fig)
    return 0


def _personalisation(console: Console, settings: LearnedPolicySettings, stage1: Path, tmp: Path,
                     seeds: list[int], quick: bool) -> dict:
    """The personalisation figures (:func:`personalisation_figures`), keys prefixed for the JSON line."""
    games = 6 if quick else 15
    console.print(f"personalisation: {len(PREFERENCES)} profiles x {len(seeds)} people x {games} games ...")
    t0 = time.perf_counter()
    f = personalisation_figures(settings.model_copy(update={"stage1_file": stage1}), tmp, seeds, games)
    return {
        "personalisation_games": f["personalisation_games"],
        "personalisation_median_games": f["median_games"],
        "personalisation_settled": f["settled"],
        "personalisation_games_by_person": f["games_by_person"],
        "personalisation_stressed_share": f["stressed_share"],
        "personalisation_task_return": f["task_return"],
        "personalisation_undesired": f["undesired"],
        "personalisation_choices": f["choices"],
        "personalisation_games_per_person": games,
        "personalisation_seeds": f["seeds"],
        "personalisation_relief_signal": settings.relief_signal,
        "personalisation_relief_reward": settings.relief_reward,
        "personalisation_s": round(time.perf_counter() - t0, 1),
    }


def _print(fig: dict) -> None:
    table = Table("figure", "value", title="deliberation")
    for k, v in fig.items():
        if k not in ("machine", "personalisation_choices"):
            table.add_row(k, json.dumps(v))
    Console().print(table)
    print(json.dumps(fig))


if __name__ == "__main__":
    sys.exit(main())
