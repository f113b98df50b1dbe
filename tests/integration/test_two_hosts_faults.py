"""Faults across two hosts (network namespaces, mutual TLS, ACL): a 30 s link cut, a router restart.

One game runs between the robot namespace (vision, speech, physio, actuation, sim) and the edge
namespace (router, deliberation); an observer in the edge namespace records it. Mid-game:

1. The veth is cut for 30 s. The robot keeps to safe behaviour: within the link lease actuation
   knows it has lost deliberation and says the neutral pause line once, and it says nothing else
   until deliberation is back (docs/actuation.md, "Losing deliberation").
   What the robot said is read on the robot itself: its log and the WAV file of every utterance.
   When the link returns, every service is visible again and traffic flows within 5 s.
2. The router is SIGKILLed and started again: every client reconnects by itself within 5 s.

The game then goes on to its end. The times are printed (docs/reliability.md has them).
"""

from __future__ import annotations

import json
import signal
import time
from pathlib import Path

import pytest

from tests.harness.hosts import ROBOT_SERVICES, certs, hosts, log_time, start_two_hosts  # noqa: F401 - fixtures

ROBOT = "twofault"
RECORD = ("DELIB_GAME", "DELIB_BEHAVIOUR", "ACTUATION_ACTIONS", "VISION_EVENTS", "PHYSIO_HEART_RATE")
CUT_S = 30.0
RECONNECT_S = 5.0
LEASE_S = 3.0
# Pruning a silently dead link stalls the (zenoh-python) router's forwarding for about 10 s
# (eclipse-zenoh/zenoh#2718, open), which can hold back the expiry of the robot's other links.
ROUTER_STALL_S = 12.0
ALL = 6


def _lines(text: str, needle: str, after: float) -> list[float]:
    """Wall times of the log lines containing ``needle`` at or after ``after``."""
    return [log_time(ln) for ln in text.splitlines() if needle in ln and log_time(ln) >= after]


def _said(data: Path, since: float, until: float) -> list[str]:
    """Command ids of the robot's utterances synthesised between two wall times (its WAV files)."""
    wavs = sorted(data.glob("actuation/*/audio/*.wav"))
    return [w.stem.split("-", 1)[1] for w in wavs if since <= w.stat().st_mtime <= until]


@pytest.mark.timeout(240)
def test_a_30s_link_cut_keeps_the_robot_safe_and_everything_reconnects_as_after_a_router_restart(
        hosts, certs, tmp_path, capsys) -> None:  # noqa: F811
    # The world's board crosses the cut link here (a real camera's does not): it is repeated, so
    # the robot sees the table again after the cut.
    two = start_two_hosts(hosts, certs, tmp_path, ROBOT, {"BRIAN_SIM__BOARD_PERIOD_S": "1.0"})
    obs = two.observer(*RECORD)
    obs.wait_for(lambda: len(obs.alive) == ALL, 40, "every service alive, seen from the edge")
    assert obs.ask("game", request={"op": "start", "user_id": "alice"})["data"]["ok"]
    obs.wait_for(lambda: len([a for a in obs.messages("actuation/actions") if a["status"] == "completed"]) >= 2
                 and obs.messages("vision/events"), 40, "the game under way")
    fig: dict = {}

    # -- 1. cut the link for 30 s -------------------------------------------------------------
    t_cut, w_cut = time.monotonic(), time.time()
    hosts.link(False)
    # Lease expiry plus the router's stall as it drops the dead links (zenoh#2718) took 13-20 s
    # in runs here; the edge must have noticed before the link returns.
    obs.wait_for(lambda: not (obs.alive & set(ROBOT_SERVICES)), CUT_S - 1.0, "the robot to vanish from the edge")
    fig["cut_robot_gone_at_edge_s"] = round(time.monotonic() - t_cut, 2)
    # The cut is the fault: it is held for its length, failing at once if anything crosses it.
    quiet_from = time.monotonic()

    def crossed() -> list[str]:
        robot_keys = ("actuation/actions", "vision/events", "physio/heart_rate")
        return [k for k in robot_keys if obs.messages(k, quiet_from)]

    obs.wait_for(lambda: crossed() or time.monotonic() >= t_cut + CUT_S, CUT_S + 5, "the end of the cut")
    assert not crossed(), f"robot traffic reached the edge through a cut link: {crossed()}"
    edge_local = [e.raw["delay_s"] for e in obs.events
                  if e.ev == "msg" and e.raw["key"].startswith("deliberation/") and e.t >= t_cut]
    fig["cut_edge_local_max_delay_s"] = max(edge_local, default=None)
    t_up, w_up = time.monotonic(), time.time()
    hosts.link(True)

    # -- back within 5 s: every token, robot -> edge traffic, edge -> robot (a status query) ----
    obs.wait_for(lambda: len(obs.alive) == ALL, RECONNECT_S, "every service visible again from the edge")
    fig["cut_all_alive_after_link_s"] = round(time.monotonic() - t_up, 2)
    hr = obs.wait_for(lambda: obs.first("physio/heart_rate", since=t_up), RECONNECT_S, "heart rate at the edge")
    fig["cut_first_robot_sample_after_link_s"] = round(hr.t - t_up, 2)
    st = obs.ask("status", service="actuation")["data"]
    fig["cut_status_answered_after_link_s"] = round(time.monotonic() - t_up, 2)
    assert fig["cut_status_answered_after_link_s"] <= RECONNECT_S, fig
    act = obs.wait_for(lambda: obs.first("actuation/actions", lambda a: a["status"] == "started", since=t_up),
                       3 * RECONNECT_S, "the robot to act on deliberation again")
    fig["cut_first_action_after_link_s"] = round(act.t - t_up, 2)

    # -- what the robot did meanwhile, read on the robot ----------------------------------------
    alog = two.log("robot/actuation")
    gone = _lines(alog, "deliberation is gone mid-game", w_cut)
    back = _lines(alog, "deliberation is back", w_cut)
    assert gone and back and gone[0] < w_up <= back[0], (gone, back, w_cut, w_up)
    fig["cut_robot_paused_after_s"] = round(gone[0] - w_cut, 2)
    fig["cut_robot_saw_deliberation_after_link_s"] = round(back[0] - w_up, 2)
    assert fig["cut_robot_paused_after_s"] <= LEASE_S + 2, fig
    assert fig["cut_robot_saw_deliberation_after_link_s"] <= RECONNECT_S, fig
    said = _said(tmp_path / "data", gone[0], back[0])
    assert said == ["actuation-pause-1"], f"while deliberation was unreachable the robot said {said}"
    assert st["peers_alive"]["deliberation"] is True and st["counters"]["deliberation_lost"] == 1, st

    # -- 2. restart the router ----------------------------------------------------------------
    w_kill = time.time()
    two.router.send_signal(signal.SIGKILL)
    assert two.router.wait(5) == -signal.SIGKILL
    obs.wait_for(lambda: not obs.alive, LEASE_S + 5, "the observer to lose the router")
    t_restart = time.monotonic()
    two.start_router()
    obs.wait_for(lambda: len(obs.alive) == ALL, 3 * RECONNECT_S, "every client back through the new router")
    fig["router_restart_to_all_alive_s"] = round(time.monotonic() - t_restart, 2)
    assert fig["router_restart_to_all_alive_s"] <= RECONNECT_S, fig
    hr = obs.wait_for(lambda: obs.first("physio/heart_rate", since=t_restart), RECONNECT_S, "traffic again")
    fig["router_restart_to_first_sample_s"] = round(hr.t - t_restart, 2)
    t_all = time.monotonic()
    # The router logs "listening" once zenoh.open has returned, which is after its clients are in.
    obs.wait_for(lambda: _lines(two.log("router"), "listening on", w_kill), 10, "the new router's log line")

    # The end may fall in an outage (then its event is lost): ask deliberation, twice a second.
    asked = {"next": 0.0}

    def over() -> bool:
        if obs.first("deliberation/game", lambda m: m["event"] == "ended"):
            return True
        if time.monotonic() < asked["next"]:
            return False
        asked["next"] = time.monotonic() + 0.5
        return obs.ask("game", request={"op": "state"}).get("data", {}).get("active") is False

    obs.wait_for(over, 120, "the game to end")
    fig["game_over_s_after_router_back"] = round(time.monotonic() - t_all, 1)
    export = obs.ask("users", request={"op": "export", "user_id": "alice"})["data"]["export"]
    assert export["counters"].get("games_completed") == 1, (export["counters"], two.tails())
    ended = obs.first("deliberation/game", lambda m: m["event"] == "ended")
    assert ended is None or ended.raw["data"]["reason"] == "all pairs found", ended
    with capsys.disabled():
        print("\ntwo-host fault figures:", json.dumps(fig))
    assert obs.close() == 0
    assert two.log("router").count("tls on, access control on") == 2
