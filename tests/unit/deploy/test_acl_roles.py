"""Who may ask what: the ACL's query rules, per role (tool, operator, each service).

The router cannot see the operation inside a query's payload, so a queryable is either open to
every role (``status``, ``echo``: what ``brian status``/``doctor`` ask) or only to ``operator``
(starting/stopping/inspecting a game, a person's learned values, listing/exporting/resetting/
deleting people's learned data). Checked on the ``access_control`` section itself.
"""

from __future__ import annotations

from common import topics
from common.security import OPERATOR, ROLES, TOOL, acl_config, operator_queryables, permitted

ROBOT = "r1"
OPEN = [q for q in topics.QUERYABLES if q.name in ("status", "echo")]
PRIVATE = [topics.DELIB_GAME_Q, topics.DELIB_POLICY_Q, topics.DELIB_USERS_Q]


def test_only_the_operator_may_query_games_and_peoples_data() -> None:
    for q in (topics.DELIB_GAME_Q, topics.DELIB_USERS_Q):
        assert [r for r in ROLES if permitted(r, "query", q.key(ROBOT))] == [OPERATOR], q.key(ROBOT)


def test_a_policy_may_be_asked_by_the_operator_and_by_another_robots_deliberation_only() -> None:
    key = topics.DELIB_POLICY_Q.key(ROBOT)
    assert [r for r in ROLES if permitted(r, "query", key)] == ["deliberation", OPERATOR]


def test_every_role_may_ask_status_and_echo() -> None:
    for q in OPEN:
        assert all(permitted(r, "query", q.key(ROBOT)) for r in ROLES), q.key(ROBOT)


def test_a_queryable_is_operator_only_unless_it_is_status_or_echo() -> None:
    # A new queryable added to the catalogue is closed to tools and services by default.
    assert set(operator_queryables()) == set(topics.QUERYABLES) - set(OPEN)
    assert set(PRIVATE) <= set(operator_queryables())


def test_wildcard_queries_are_not_a_way_round() -> None:
    for role in (TOOL, *topics.SERVICES):
        for key in ("brian/**", f"brian/{ROBOT}/**", f"brian/{ROBOT}/deliberation/q/*", "brian/*/deliberation/**"):
            assert not permitted(role, "query", key), (role, key)
    # Rules name each service's status: a query across services is not included in any of them.
    assert not permitted(TOOL, "query", f"brian/{ROBOT}/*/q/status")
    assert permitted(TOOL, "query", "brian/*/vision/q/status")


def test_tool_and_operator_read_everything_and_publish_nothing() -> None:
    for role in (TOOL, OPERATOR):
        for t in topics.TOPICS:
            assert permitted(role, "declare_subscriber", t.key(ROBOT))
            assert not permitted(role, "put", t.key(ROBOT))
        for q in topics.QUERYABLES:
            assert not permitted(role, "declare_queryable", q.key(ROBOT))
            assert not permitted(role, "reply", q.key(ROBOT))
        assert permitted(role, "liveliness_query", topics.liveliness_pattern(ROBOT))
        assert not permitted(role, "liveliness_token", topics.liveliness_key(ROBOT, "deliberation"))


def test_services_still_serve_only_their_own_queryables() -> None:
    for q in topics.QUERYABLES:
        assert [r for r in ROLES if permitted(r, "declare_queryable", q.key(ROBOT))] == [q.service]


def test_the_operator_is_a_subject_of_its_own() -> None:
    acl = acl_config()
    assert {s["id"] for s in acl["subjects"]} == {*topics.SERVICES, TOOL, OPERATOR}
    assert {"id": OPERATOR, "cert_common_names": [OPERATOR]} in acl["subjects"]
    assert acl["default_permission"] == "deny"
    assert not permitted("router", "query", topics.DELIB_GAME_Q.key(ROBOT))  # no policy: denied
