"""The ACL on a real router (loopback, mutual TLS): who may ask which queryable.

A router with the generated access control listens on 127.0.0.1; a ``deliberation`` session
serves stand-ins of its queryables; every other role asks them. Allowed queries are asked first,
over the same links, so that a denied one's silence is the ACL and not a route still forming.
"""

from __future__ import annotations

import threading

from common import topics
from common.security import OPERATOR, TOOL
from tests.harness.hosts import certs, loopback_router  # noqa: F401 - fixtures

ROBOT = "aclr"
PRIVATE = (topics.DELIB_GAME_Q, topics.DELIB_USERS_Q, topics.DELIB_POLICY_Q)
DENIED_WAIT_S = 1.0
"""How long a denied query is given to (not) be answered; an allowed one takes milliseconds."""


def _replies(handler) -> list[bytes]:
    return [r.ok.payload.to_bytes() for r in handler if r.ok is not None]


def test_only_the_operator_certificate_may_start_games_or_touch_peoples_data(loopback_router) -> None:
    import zenoh

    served: list[str] = []
    lock = threading.Lock()

    def answer(query) -> None:
        with lock:
            served.append(str(query.key_expr))
        query.reply(query.key_expr, b"done")

    roles = (TOOL, OPERATOR, *topics.SERVICES)
    sessions = {}
    try:
        # The server is a session of its own: a session's own queryables answer it without the router.
        server = sessions["server"] = zenoh.open(loopback_router.for_service("deliberation").to_zenoh())
        for q in (*PRIVATE, topics.status_queryable("deliberation")):
            server.declare_queryable(q.key(ROBOT), answer, complete=True)
        for role in roles:
            net = loopback_router.for_tool(role) if role in (TOOL, OPERATOR) else loopback_router.for_service(role)
            sessions[role] = zenoh.open(net.to_zenoh())
        status = topics.status_queryable("deliberation").key(ROBOT)
        # Allowed first: every role reaches deliberation's status; the operator reaches each private one.
        for role in roles:
            assert _replies(sessions[role].get(status, timeout=5)) == [b"done"], role
        for q in PRIVATE:
            assert _replies(sessions[OPERATOR].get(q.key(ROBOT), payload=b"x", timeout=5)) == [b"done"], q.name
        # Another robot's deliberation may ask what this one would do (and nothing else private).
        policy = topics.DELIB_POLICY_Q.key(ROBOT)
        assert _replies(sessions["deliberation"].get(policy, payload=b"x", timeout=5)) == [b"done"]
        with lock:
            served.clear()
        # Denied: every other role, every private queryable, all asked at once.
        asked = [(role, q, sessions[role].get(q.key(ROBOT), payload=b"x", timeout=DENIED_WAIT_S))
                 for role in roles if role != OPERATOR for q in PRIVATE
                 if not (role == "deliberation" and q is topics.DELIB_POLICY_Q)]
        wild = [(role, key, sessions[role].get(key, payload=b"x", timeout=DENIED_WAIT_S))
                for role in (TOOL, "vision") for key in (f"brian/{ROBOT}/**", f"brian/{ROBOT}/deliberation/q/*")]
        got = [(role, q.name) for role, q, h in asked if _replies(h)]
        got += [(role, key) for role, key, h in wild if _replies(h)]
        assert got == []
        with lock:
            assert served == []  # the queries never reached deliberation
    finally:
        for s in sessions.values():
            s.close()
