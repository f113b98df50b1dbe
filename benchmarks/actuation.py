"""Actuation benchmark: from a behaviour command on the bus to the robot's first audio sample.

Run ``python -m benchmarks.actuation`` (``--quick`` for a smoke run). The actuation service runs
as a real child process, configured as ``brian demo`` runs it (``virtual`` face streaming frames
and saving keyframes, espeak-ng, ``audio: auto`` -- WAV files on a machine without a sound
device -- at time scale 8), on loopback Zenoh with multicast scouting off. This process publishes
behaviour commands on ``deliberation/behaviour`` one at a time, waiting for each to complete as
deliberation does, with robot lines of the game in every emotion.

Figures (wall clock, one host, so the two processes share ``time.time_ns``):

* ``command_to_audio_ms``: from just before the command is published to the moment the service
  handed the first synthesised sample to the sound device or file (``audio_start_ns`` in its
  ``started`` report). p50 is the median of per-round medians; p90/p99 pool every sample.
* ``command_to_started_ms``: to the arrival of the ``started`` report here (its duration is known
  only once synthesis is complete).
* ``completion_lag_ms``: how late ``completed`` arrives after first sample + duration / time scale.
* ``espeak_first_sample_ms``: bare espeak-ng in this process (spawn, write the text, read up to
  the first PCM sample) for the same lines and prosody, interleaved with the service's rounds:
  the floor the service's figure is built on.

The last line printed is one JSON object with every figure; ``command_to_audio_ms_p50`` must stay
below 150 ms.
"""

from __future__ import annotations

import argparse
import json
import os
import shutil
import signal
import subprocess
import sys
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path
from typing import Any

from benchmarks._util import Children, machine_info, percentile, start_watchdog, stop_on_stdin_eof, summarize_rounds
from common import topics
from common.bus import Inbox, Publisher, ZenohBus
from common.config import CommonSettings, NetworkSettings
from common.messages.base import DecodeError, decode
from common.messages.deliberation import BehaviourCommand
from common.topics import liveliness_pattern, parse_liveliness_key
from services.cli.ports import free_base_port

MODULE = "benchmarks.actuation"
ROBOT = "bench"
HOST = "127.0.0.1"
TIME_SCALE = 8.0
BAR_MS = 150.0

LINES = [
    ("greet", "Hi, my name is Brian. I am glad you want to play the memory game with me. Let's start.", "neutral",
     "wave"),
    ("instruct.flip_back", "Those two do not match. Please turn both cards face down again.", "neutral", "point"),
    ("help.hint", "Try the card at D1. Nobody has turned it over yet.", "neutral", "point"),
    ("celebrate", "Well done, you found the two cat cards!", "happy", "clap"),
    ("encourage", "Good try. You will find it next time.", "happy", "open_arms"),
    ("instruct.reengage", "Are you still there? Let's keep playing. Please turn over a card.", "sad", "lean_in"),
    ("clarify.confirm", "I think you said: can you help me. Is that right?", "happy", "lean_in"),
    ("closing", "Congratulations, you have completed the memory game.", "happy", "clap"),
]


@dataclass(frozen=True)
class Plan:
    """How much to measure."""

    rounds: int = 5
    warmup: int = 3
    budget_s: float = 180.0
    """Hard stop for the whole run; a normal run takes about a minute."""

    @classmethod
    def quick(cls) -> Plan:
        return cls(rounds=2, warmup=2, budget_s=90.0)


# -- the child: the real actuation service -------------------------------------------------------
def child(port: int, out_dir: str) -> int:
    """Run the actuation service as the demo configures it, until SIGTERM or the parent goes."""
    import logging

    from services.actuation.config import ActuationConfig, ActuationSettings
    from services.actuation.service import ActuationService

    logging.basicConfig(level=logging.WARNING, format="%(asctime)s bench-actuation %(levelname)s %(message)s")
    cfg = ActuationConfig(
        common=CommonSettings(robot=ROBOT, time_scale=TIME_SCALE, log_level="WARNING", data_dir=Path(out_dir)),
        network=NetworkSettings(host=HOST, base_port=port),
        actuation=ActuationSettings(driver="virtual", tts="espeak", audio="auto", print_transcript=False),
    )
    svc = ActuationService(cfg)
    stop_on_stdin_eof(svc.request_stop)
    return svc.run()


# -- the baseline: bare espeak-ng ----------------------------------------------------------------
def espeak_first_sample_ms(text: str, rate: int, pitch: int, volume: int) -> float:
    """Spawn espeak-ng, write ``text``, read until the first PCM byte after the 44-byte header."""
    exe = shutil.which("espeak-ng") or "espeak-ng"
    t0 = time.perf_counter_ns()
    p = subprocess.Popen([exe, "--stdout", "--stdin", "-v", "en-us", "-s", str(rate), "-p", str(pitch), "-a",
                          str(volume)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, stderr=subprocess.DEVNULL)
    assert p.stdin is not None and p.stdout is not None
    p.stdin.write(text.encode())
    p.stdin.close()
    got = b""
    while len(got) <= 44:
        more = p.stdout.read1(8192)
        if not more:
            break
        got += more
    t1 = time.perf_counter_ns()
    p.stdout.read()
    p.wait()
    return (t1 - t0) / 1e6


# -- the parent ----------------------------------------------------------------------------------
class Bench:
    """A tool session on the child's bus: publishes commands and collects the reports."""

    def __init__(self, port: int) -> None:
        self.net = NetworkSettings(host=HOST, base_port=port)
        self.bus = ZenohBus("bench-actuation", self.net.for_tool()).open()
        self.inbox = Inbox()
        self.bus.subscribe(topics.ACTUATION_ACTIONS, ROBOT, self.inbox)
        self.pub = Publisher(self.bus, topics.DELIB_BEHAVIOUR, ROBOT)
        self.n = 0

    def wait_alive(self, timeout: float) -> None:
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            alive = {p[1] for k in self.bus.alive(liveliness_pattern(ROBOT), timeout=0.5)
                     if (p := parse_liveliness_key(k))}
            if "actuation" in alive:
                return
        raise TimeoutError(f"the actuation service was not alive after {timeout:.0f} s")

    def perform(self, behaviour: str, text: str, emotion: str, gesture: str, timeout: float = 30.0) -> dict[str, Any]:
        """Publish one command and wait for it to complete; returns its timings."""
        self.n += 1
        cid = f"bench-{self.n}"
        cmd = BehaviourCommand(command_id=cid, game_id="bench", behaviour=behaviour, utterance=text,
                               emotion=emotion, gesture=gesture)  # type: ignore[arg-type]
        t_pub = time.time_ns()
        self.pub.put(cmd)
        started = None
        t_started = 0
        deadline = time.monotonic() + timeout
        while time.monotonic() < deadline:
            item = self.inbox.get(0.5)
            if item is None:
                continue
            t_recv = time.time_ns()
            try:
                _, st = decode(item.payload)
            except DecodeError:
                continue
            if st.command_id != cid:  # type: ignore[attr-defined]
                continue
            if st.status == "started":  # type: ignore[attr-defined]
                started, t_started = st, t_recv
            elif st.status == "completed" and started is not None:  # type: ignore[attr-defined]
                audio0 = started.audio_start_ns
                return {
                    "to_audio_ns": audio0 - t_pub,
                    "to_started_ns": t_started - t_pub,
                    "lag_ns": t_recv - audio0 - started.duration_s / TIME_SCALE * 1e9,
                    "audio_s": started.audio_s,
                    "rate": started.sent["voice"]["rate"],
                    "pitch": started.sent["voice"]["pitch"],
                    "volume": started.sent["voice"]["volume"],
                    "audio": started.sent["voice"]["audio"],
                }
            else:
                raise RuntimeError(f"{cid} ended {st.status}: {st.error}")  # type: ignore[attr-defined]
        raise TimeoutError(f"{cid} did not complete within {timeout:.0f} s")

    def close(self) -> None:
        self.bus.close()


def measure(plan: Plan, children: Children, log: Any) -> dict[str, Any]:
    port = free_base_port(HOST)
    out = tempfile.mkdtemp(prefix="brian-bench-actuation-")
    t0 = time.monotonic()
    children.start("actuation", MODULE, ["--child", "--port", str(port), "--dir", out])
    bench = Bench(port)
    try:
        bench.wait_alive(30.0)
        startup_s = time.monotonic() - t0
        log(f"actuation alive after {startup_s:.1f} s; warm-up")
        for i in range(plan.warmup):
            bench.perform(*LINES[i % len(LINES)])
        ours: list[list[float]] = []
        started: list[list[float]] = []
        lag: list[float] = []
        bare: list[list[float]] = []
        audio_s: list[float] = []
        audio_kind = "?"
        for r in range(plan.rounds):
            children.check_alive()
            rs, rt, rb = [], [], []
            order = LINES[r % len(LINES):] + LINES[: r % len(LINES)]
            for line in order:
                res = bench.perform(*line)
                rs.append(res["to_audio_ns"])
                rt.append(res["to_started_ns"])
                lag.append(res["lag_ns"] / 1e6)
                audio_s.append(res["audio_s"])
                audio_kind = res["audio"]
                rb.append(espeak_first_sample_ms(line[1], res["rate"], res["pitch"], res["volume"]) * 1e6)
            ours.append(rs)
            started.append(rt)
            bare.append(rb)
            log(f"round {r + 1}/{plan.rounds}: command->audio median {sorted(rs)[len(rs) // 2] / 1e6:.1f} ms")
        return {"ours": ours, "started": started, "bare": bare, "lag_ms": lag, "audio_s": audio_s,
                "audio": audio_kind, "startup_s": startup_s, "out_dir": out}
    finally:
        bench.close()
        codes = children.stop_all()
        shutil.rmtree(out, ignore_errors=True)
        if any(c not in (0, None) for c in codes.values()):
            log(f"child exit codes {codes}")


def figures(plan: Plan, res: dict[str, Any], info: dict[str, Any], total_s: float) -> dict[str, Any]:
    def r3(x: float) -> float:
        return round(x, 3)

    audio = summarize_rounds(res["ours"])
    started = summarize_rounds(res["started"])
    bare = summarize_rounds(res["bare"])
    lag = res["lag_ms"]
    return {
        "benchmark": "actuation",
        "command_to_audio_ms_p50": r3(audio["p50_ms"]),
        "command_to_audio_ms_p90": r3(audio["p90_ms"]),
        "command_to_audio_ms_p99": r3(audio["p99_ms"]),
        "bar_ms": BAR_MS,
        "ok": audio["p50_ms"] < BAR_MS,
        "command_to_started_ms_p50": r3(started["p50_ms"]),
        "completion_lag_ms_p50": r3(sorted(lag)[len(lag) // 2]),
        "completion_lag_ms_max": r3(max(lag)),
        "espeak_first_sample_ms_p50": r3(bare["p50_ms"]),
        "espeak_first_sample_ms_p90": r3(bare["p90_ms"]),
        "audio_s_mean": r3(sum(res["audio_s"]) / len(res["audio_s"])),
        "audio_output": res["audio"],
        "time_scale": TIME_SCALE,
        "detail": {"command_to_audio": {k: r3(v) for k, v in audio.items()},
                   "command_to_started": {k: r3(v) for k, v in started.items()},
                   "espeak_first_sample": {k: r3(v) for k, v in bare.items()},
                   "completion_lag_ms_p90": r3(percentile(lag, 90))},
        "plan": asdict(plan),
        "lines": len(LINES),
        "startup_s": round(res["startup_s"], 2),
        "total_s": round(total_s, 1),
        "machine": {**info, "loadavg_1m_end": round(os.getloadavg()[0], 2)},
    }


def render(fig: dict[str, Any]) -> None:
    from rich.console import Console
    from rich.table import Table

    console = Console(width=120)
    m = fig["machine"]
    console.print(f"[bold]actuation benchmark[/bold]  {m['date']}  {m['cpu_count']} CPU ({m['cpu_model']}), "
                  f"Python {m['python']}, load {m['loadavg_1m_start']}→{m['loadavg_1m_end']}; audio to "
                  f"{fig['audio_output']}, time scale {fig['time_scale']:g}, mean utterance {fig['audio_s_mean']} s")
    d = fig["detail"]
    t = Table(title="latency (ms): p50 = median of per-round medians; p90/p99 over all samples")
    for col in ("measurement", "p50", "p90", "p99", "round p50 min–max", "samples"):
        t.add_column(col, justify="left" if col == "measurement" else "right")
    for key, label in (("command_to_audio", "command published → first audio sample (service)"),
                       ("command_to_started", "command published → 'started' report received"),
                       ("espeak_first_sample", "bare espeak-ng: spawn → first PCM sample")):
        s = d[key]
        t.add_row(label, f"{s['p50_ms']:.1f}", f"{s['p90_ms']:.1f}", f"{s['p99_ms']:.1f}",
                  f"{s['round_p50_min_ms']:.1f}–{s['round_p50_max_ms']:.1f}", str(int(s["samples"])))
    t.add_row("'completed' lag after first sample + duration / scale", f"{fig['completion_lag_ms_p50']:.1f}",
              f"{d['completion_lag_ms_p90']:.1f}", "", f"max {fig['completion_lag_ms_max']:.1f}", "")
    console.print(t)
    ok = "[green]OK[/green]" if fig["ok"] else "[red]MISSED[/red]"
    console.print(f"command_to_audio_ms_p50 = {fig['command_to_audio_ms_p50']:.1f} ms (bar < {BAR_MS:g} ms) {ok}; "
                  f"total {fig['total_s']} s")


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m benchmarks.actuation", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="two rounds (smoke run, ~20 s)")
    ap.add_argument("--rounds", type=int, help="rounds of every line")
    ap.add_argument("--child", action="store_true", help=argparse.SUPPRESS)
    ap.add_argument("--port", type=int, help=argparse.SUPPRESS)
    ap.add_argument("--dir", help=argparse.SUPPRESS)
    args = ap.parse_args(argv)
    if args.child:
        return child(args.port, args.dir)
    plan = Plan.quick() if args.quick else Plan()
    if args.rounds:
        plan = Plan(rounds=args.rounds, warmup=plan.warmup, budget_s=plan.budget_s)
    t0 = time.monotonic()
    info = machine_info()
    children = Children()

    def on_term(*_: object) -> None:
        raise SystemExit(143)

    signal.signal(signal.SIGTERM, on_term)

    watchdog = start_watchdog(plan.budget_s, children.kill_all, "actuation")
    log = lambda s: print(f"[actuation] {s}", file=sys.stderr, flush=True)  # noqa: E731
    try:
        res = measure(plan, children, log)
    except (TimeoutError, RuntimeError) as exc:
        print(f"benchmark failed: {exc}", file=sys.stderr)
        print(json.dumps({"benchmark": "actuation", "error": str(exc)}))
        return 1
    except KeyboardInterrupt:
        print(json.dumps({"benchmark": "actuation", "error": "interrupted"}))
        return 130
    finally:
        children.stop_all()
        watchdog.cancel()
    fig = figures(plan, res, info, time.monotonic() - t0)
    render(fig)
    print(json.dumps(fig), flush=True)
    return 0 if fig["ok"] else 2


if __name__ == "__main__":
    sys.exit(main())
