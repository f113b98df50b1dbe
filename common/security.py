"""Zenoh TLS keys and the access-control list, generated from the config and the topic catalogue.

Nothing here spells a key by hand: every rule comes from :data:`common.topics.TOPICS`,
:data:`common.topics.QUERYABLES` and the liveliness layout, so a new stream is covered the day it
is added to the catalogue.

The ACL (enforced by ``brian router``; subjects are mTLS certificate common names):

- each service may **publish** (put/delete) only the streams the catalogue says it publishes,
  **serve** (declare a queryable on, reply on) only its own queryables, and declare only its own
  liveliness token;
- every role may subscribe and watch liveliness anywhere under ``brian/``, and ask the
  read-only queryables, ``status`` and ``echo``, of every service (:func:`open_queryables`);
- every other queryable (``deliberation/game``: start, stop, state of a game;
  ``deliberation/users``: list, export, reset, delete people's learned data;
  ``deliberation/policy``: a named person's learned values) may be asked only by the
  ``operator`` role (:func:`operator_queryables`), and ``deliberation/policy`` also by another
  robot's ``deliberation`` (:data:`PEER_QUERYABLES`). The router cannot see the operation inside a
  query's payload, so a queryable is open or operator-only as a whole, and one added to the
  catalogue is operator-only until it is listed as open;
- the ``tool`` role (``brian status``, ``echo``, ``doctor``) and the ``operator`` role (whoever
  runs games and manages people's data) publish nothing, serve nothing, declare no token;
- so only ``deliberation`` can put on ``deliberation/behaviour`` and ``deliberation/stop``,
  the two streams actuation obeys: only deliberation may command actuation;
- everything the router sends out (egress) is allowed: what reaches a client was already
  checked on its way in;
- anything else is denied (``default_permission: deny``).
"""

from __future__ import annotations

from typing import Any, Protocol

from common.topics import PREFIX, QUERYABLES, SERVICES, TOPICS, Queryable

TOOL = "tool"
"""Certificate common name of command-line tools (read-only on the bus: subscribe, status, echo)."""
OPERATOR = "operator"
"""Certificate common name of the operator: may also start/stop games and manage people's data."""
ROUTER = "router"
"""Certificate common name of the router (the listener's certificate)."""
ROLES = (*SERVICES, TOOL, OPERATOR)
"""Every ACL subject (certificate common names a client may present)."""
OPEN_QUERYABLE_NAMES = ("status", "echo")
"""Queryables every role may ask: they change nothing and tell nothing about people."""
PEER_QUERYABLES = {"policy": ("deliberation",)}
"""Queryables some services may ask besides the operator: another robot's deliberation may ask
what this one would do (issue 4: the policy is "usable by other robots or an operator tool")."""


class _Tls(Protocol):
    mtls: bool
    verify_name: bool

    def files(self, name: str) -> tuple[Any, Any, Any]: ...


def tls_keys(tls: _Tls, name: str) -> dict[str, Any]:
    """The Zenoh config keys (notes/zenoh.md section 3) for a process presenting ``name``'s certificate.

    Both the listener and the connector keys are set: a mesh peer does both, and a client or
    router simply never uses the other half.
    """
    ca, cert, key = (str(p) for p in tls.files(name))
    return {
        "transport/link/tls/root_ca_certificate": ca,
        "transport/link/tls/listen_certificate": cert,
        "transport/link/tls/listen_private_key": key,
        "transport/link/tls/connect_certificate": cert,
        "transport/link/tls/connect_private_key": key,
        "transport/link/tls/enable_mtls": bool(tls.mtls),
        "transport/link/tls/verify_name_on_connect": bool(tls.verify_name),
    }


def _any_robot(key_for_robot: str) -> str:
    # Catalogue keys are brian/<robot>/...; the ACL covers every robot on the network.
    parts = key_for_robot.split("/")
    parts[1] = "*"
    return "/".join(parts)


def published_keys(service: str) -> list[str]:
    """Key expressions ``service`` may put on: the streams the catalogue gives it."""
    return sorted(_any_robot(t.key("r")) for t in TOPICS if t.service == service)


def served_keys(service: str) -> list[str]:
    """Key expressions ``service`` may serve queries on."""
    return sorted({_any_robot(q.key("r")) for q in QUERYABLES if q.service == service})


def token_key(service: str) -> str:
    """The liveliness key ``service`` may declare (every robot)."""
    return f"{PREFIX}/*/alive/{service}"


def open_queryables() -> list[Queryable]:
    """The catalogue queryables every role may ask (:data:`OPEN_QUERYABLE_NAMES`)."""
    return [q for q in QUERYABLES if q.name in OPEN_QUERYABLE_NAMES]


def operator_queryables() -> list[Queryable]:
    """The catalogue queryables only :data:`OPERATOR` may ask: all the others."""
    return [q for q in QUERYABLES if q.name not in OPEN_QUERYABLE_NAMES]


def _query_keys(queryables: list[Queryable]) -> list[str]:
    return sorted({_any_robot(q.key("r")) for q in queryables})


_READ = ["declare_subscriber", "declare_liveliness_subscriber", "liveliness_query"]
_ALL_MESSAGES = ["put", "delete", "declare_subscriber", "query", "reply", "declare_queryable",
                 "liveliness_token", "declare_liveliness_subscriber", "liveliness_query"]


def acl_config() -> dict[str, Any]:
    """The router's ``access_control`` section."""
    everything = [f"{PREFIX}/**"]
    rules: list[dict[str, Any]] = [
        {"id": "egress", "permission": "allow", "flows": ["egress"], "messages": _ALL_MESSAGES,
         "key_exprs": everything},
        {"id": "read", "permission": "allow", "flows": ["ingress"], "messages": _READ, "key_exprs": everything},
        {"id": "query_open", "permission": "allow", "flows": ["ingress"], "messages": ["query"],
         "key_exprs": _query_keys(open_queryables())},
        {"id": "query_operator", "permission": "allow", "flows": ["ingress"], "messages": ["query"],
         "key_exprs": _query_keys(operator_queryables())},
    ]
    subjects: list[dict[str, Any]] = []
    policies: list[dict[str, Any]] = []
    for svc in SERVICES:
        own: list[str] = []
        if published_keys(svc):
            rules.append({"id": f"{svc}_publish", "permission": "allow", "flows": ["ingress"],
                          "messages": ["put", "delete"], "key_exprs": published_keys(svc)})
            own.append(f"{svc}_publish")
        if served_keys(svc):
            rules.append({"id": f"{svc}_serve", "permission": "allow", "flows": ["ingress"],
                          "messages": ["declare_queryable", "reply"], "key_exprs": served_keys(svc)})
            own.append(f"{svc}_serve")
        rules.append({"id": f"{svc}_token", "permission": "allow", "flows": ["ingress"],
                      "messages": ["liveliness_token"], "key_exprs": [token_key(svc)]})
        own.append(f"{svc}_token")
        peer = [q for q in QUERYABLES if svc in PEER_QUERYABLES.get(q.name, ())]
        if peer:
            rules.append({"id": f"{svc}_query_peer", "permission": "allow", "flows": ["ingress"],
                          "messages": ["query"], "key_exprs": _query_keys(peer)})
            own.append(f"{svc}_query_peer")
        subjects.append({"id": svc, "cert_common_names": [svc]})
        policies.append({"id": f"{svc}_policy", "rules": ["egress", "read", "query_open", *own],
                         "subjects": [svc]})
    subjects.append({"id": TOOL, "cert_common_names": [TOOL]})
    policies.append({"id": f"{TOOL}_policy", "rules": ["egress", "read", "query_open"], "subjects": [TOOL]})
    subjects.append({"id": OPERATOR, "cert_common_names": [OPERATOR]})
    policies.append({"id": f"{OPERATOR}_policy", "rules": ["egress", "read", "query_open", "query_operator"],
                     "subjects": [OPERATOR]})
    return {"enabled": True, "default_permission": "deny", "rules": rules, "subjects": subjects,
            "policies": policies}


def may_publish(role: str, key: str) -> bool:
    """Whether the generated ACL lets ``role`` put on the concrete ``key`` (for docs and tests)."""
    parts = key.split("/")
    for pattern in published_keys(role) if role in SERVICES else []:
        p = pattern.split("/")
        if len(p) == len(parts) and all(a == "*" or a == b for a, b in zip(p, parts)):
            return True
    return False


def _includes(pattern: str, key: str) -> bool:
    """Whether key expression ``pattern`` includes ``key`` (``*``: one chunk, ``**``: any number)."""
    p, k = pattern.split("/"), key.split("/")

    def match(i: int, j: int) -> bool:
        if i == len(p):
            return j == len(k)
        if p[i] == "**":
            return any(match(i + 1, n) for n in range(j, len(k) + 1))
        if j == len(k):
            return False
        # A chunk of the key is included by "*" or by itself; a wildcard in the key is included
        # only by a wildcard at least as wide.
        if k[j] == "**":
            return False
        return (p[i] == "*" or p[i] == k[j]) and match(i + 1, j + 1)

    return match(0, 0)


def permitted(role: str, message: str, key: str, flow: str = "ingress") -> bool:
    """Whether the generated ACL lets ``role`` send ``message`` on ``key`` (for docs and tests).

    As the router decides (zenoh 1.x, ``default_permission: deny``): allowed when a rule of the
    role's policies for this flow and message has a key expression that *includes* ``key``; so
    a query on ``brian/**`` is not let through by a rule for ``brian/*/*/q/status``.
    """
    acl = acl_config()
    subjects = {s["id"] for s in acl["subjects"] if role in s["cert_common_names"]}
    rule_ids = {r for pol in acl["policies"] if subjects & set(pol["subjects"]) for r in pol["rules"]}
    return any(_includes(pattern, key)
               for rule in acl["rules"]
               if rule["id"] in rule_ids and rule["permission"] == "allow" and flow in rule["flows"]
               and message in rule["messages"]
               for pattern in rule["key_exprs"])
