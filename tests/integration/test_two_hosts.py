"""Robot and edge PC as two hosts: network namespaces joined by a veth pair, mutual TLS, ACL.

The edge namespace runs ``brian router`` and ``brian up --services deliberation``; the robot
namespace runs ``brian up --services vision,speech,physio,actuation,sim --connect tls/EDGE:PORT``.
An observer (``tests/harness/observer.py`` inside the edge namespace, with the ``operator``
certificate: the ACL lets only the operator start games) starts a game and the test waits for
its end. Traffic stays inside the two namespaces.

The certificate and role tests need no namespaces: they run a router on loopback.
"""

from __future__ import annotations

import threading
import time

import pytest

from tests.harness.hosts import certs, hosts, loopback_router, start_two_hosts  # noqa: F401 - fixtures

ROBOT = "twohost"
RECORD = ("DELIB_GAME", "DELIB_BEHAVIOUR", "ACTUATION_ACTIONS", "VISION_EVENTS")


# --- the two-host game ---------------------------------------------------------------------

def test_a_whole_game_across_two_hosts_over_mutual_tls(hosts, certs, tmp_path) -> None:  # noqa: F811
    two = start_two_hosts(hosts, certs, tmp_path, ROBOT)
    obs = two.observer(*RECORD)
    obs.wait_for(lambda: len(obs.alive) == 6, 40, "every service alive, seen from the edge")
    assert obs.ask("game", request={"op": "start", "user_id": "alice"})["data"]["ok"]
    ended = obs.wait_for(lambda: obs.first("deliberation/game", lambda m: m["event"] == "ended"), 100,
                         "the game to end").raw["data"]
    assert ended["reason"] == "all pairs found", two.tails()
    cmds = {m["command_id"] for m in obs.messages("deliberation/behaviour")}
    done = {m["command_id"] for m in obs.messages("actuation/actions") if m["status"] == "completed"}
    assert sorted(cmds - done) == []
    assert obs.close() == 0
    assert "tls on, access control on" in two.log("router")
    assert hosts.stop(two.router) == 0


# --- certificates and roles (loopback router) ----------------------------------------------

def test_a_client_without_a_valid_certificate_cannot_connect(loopback_router, tmp_path) -> None:
    import zenoh

    from common.config import TlsSettings
    from services.cli.certs import make_certs

    no_cert = loopback_router.model_copy(update={"tls": loopback_router.tls.model_copy(update={"mtls": False})})
    with pytest.raises(zenoh.ZError):
        zenoh.open(no_cert.for_tool().to_zenoh())
    other_ca = tmp_path / "other"
    make_certs(other_ca, names=["tool"])  # same name, signed by another CA
    forged = loopback_router.model_copy(update={"tls": TlsSettings(
        ca=loopback_router.tls.ca, cert=str(other_ca / "{name}.pem"), key=str(other_ca / "{name}.key"))})
    with pytest.raises(zenoh.ZError):
        zenoh.open(forged.for_tool().to_zenoh())
    with zenoh.open(loopback_router.for_tool().to_zenoh()):  # the real one does
        pass


def test_a_valid_certificate_with_the_wrong_role_cannot_command_actuation(loopback_router) -> None:
    import zenoh

    from common import topics

    behaviour = topics.DELIB_BEHAVIOUR.key(ROBOT)
    got: list[bytes] = []
    cond = threading.Condition()

    def on_sample(s) -> None:
        with cond:
            got.append(s.payload.to_bytes())
            cond.notify_all()

    with zenoh.open(loopback_router.for_service("actuation").to_zenoh()) as act, \
            zenoh.open(loopback_router.for_service("vision").to_zenoh()) as vision, \
            zenoh.open(loopback_router.for_tool().to_zenoh()) as tool, \
            zenoh.open(loopback_router.for_service("deliberation").to_zenoh()) as delib:
        act.declare_subscriber(behaviour, on_sample)
        vpub = vision.declare_publisher(behaviour)
        tpub = tool.declare_publisher(behaviour)
        dpub = delib.declare_publisher(behaviour)
        deadline = time.monotonic() + 5
        while not dpub.matching_status.matching and time.monotonic() < deadline:
            with cond:
                cond.wait(0.05)
        # Denied ones first, then the allowed one: the same router path, so once deliberation's
        # command has arrived the others would have too.
        vpub.put(b"from-vision")
        tpub.put(b"from-tool")
        dpub.put(b"from-deliberation")
        with cond:
            cond.wait_for(lambda: b"from-deliberation" in got, timeout=5)
        assert got == [b"from-deliberation"]
