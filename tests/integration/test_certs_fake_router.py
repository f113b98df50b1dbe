"""A certificate that is not the router's cannot pose as the router (loopback, mutual TLS).

A Zenoh router is started on 127.0.0.1 presenting a role's certificate (signed by the right CA,
but client-only and naming no host); a client dialling the router's address must refuse it.
The same router with ``router.pem`` is accepted, so the refusal is the certificate's.
"""

from __future__ import annotations

import time

import pytest

from common.security import OPERATOR, ROUTER, TOOL
from tests.harness.hosts import certs  # noqa: F401 - fixture

CONNECT_TIMEOUT_MS = 1000
BOUND_S = 10.0
"""A refusal must come within this (the client gives up after CONNECT_TIMEOUT_MS)."""


def _networks(certs, who: str, verify_name: bool = True):
    """(the fake router's settings presenting ``who``'s certificate, the clients' settings)."""
    from common.config import NetworkSettings, TlsSettings
    from services.cli.ports import free_base_port

    port = free_base_port(count=1)
    tls = TlsSettings(ca=certs / "ca.pem", cert=str(certs / "{name}.pem"), key=str(certs / "{name}.key"),
                      verify_name=verify_name)
    clients = NetworkSettings(layout="router", router=[f"tls/127.0.0.1:{port}"], tls=tls,
                              connect_timeout_ms=CONNECT_TIMEOUT_MS)
    fake = clients.model_copy(update={"access_control": False, "tls": tls.model_copy(update={
        "cert": str(certs / f"{who}.pem"), "key": str(certs / f"{who}.key")})})
    return fake.for_router(), clients


def _client_connects(certs, who: str, verify_name: bool = True, client: str = TOOL) -> bool:
    import zenoh

    router, clients = _networks(certs, who, verify_name)
    assert router.multicast_scouting is False
    with zenoh.open(router.to_zenoh()):
        t0 = time.monotonic()
        try:
            net = clients.for_tool(client) if client in (TOOL, OPERATOR) else clients.for_service(client)
            with zenoh.open(net.to_zenoh()):
                return True
        except zenoh.ZError:
            assert time.monotonic() - t0 < BOUND_S
            return False


def test_the_real_router_certificate_is_accepted(certs) -> None:
    assert _client_connects(certs, ROUTER)
    assert _client_connects(certs, ROUTER, client="actuation")


@pytest.mark.parametrize("who", [TOOL, OPERATOR, "vision", "deliberation"])
def test_a_role_certificate_posing_as_the_router_is_refused(certs, who) -> None:
    assert not _client_connects(certs, who, client="actuation")


def test_refused_even_when_names_are_not_verified(certs) -> None:
    # verify_name off: the client still requires a server certificate (serverAuth usage).
    assert _client_connects(certs, ROUTER, verify_name=False)
    assert not _client_connects(certs, TOOL, verify_name=False, client="actuation")


def test_a_certificate_made_as_a_listener_can_serve(tmp_path) -> None:
    # brian certs --listeners vision (the mesh layout with protocol tls): vision's may serve.
    from services.cli.certs import make_certs

    make_certs(tmp_path, names=["vision", TOOL], listeners=["vision"])
    assert _client_connects(tmp_path, "vision")
