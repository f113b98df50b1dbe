"""The deliberation ``policy`` queryable answers from the person's current values, never stale ones."""

from __future__ import annotations

from pathlib import Path

import pytest

from common.config import load_config
from common.messages.deliberation import PolicyRequest, UsersRequest
from common.service import ServeError
from services.deliberation.config import DeliberationConfig
from services.deliberation.learned import Update
from services.deliberation.service import DeliberationService

REQ = PolicyRequest(user_id="ida", state={"human_act": "ask_help", "face_up": 1, "user_state": "stressed"})


@pytest.fixture
def service(tmp_path: Path, stage1_policy: Path, monkeypatch: pytest.MonkeyPatch):
    for key, value in {"BRIAN_COMMON__DATA_DIR": str(tmp_path), "BRIAN_DELIBERATION__POLICY": "maxq",
                       "BRIAN_DELIBERATION__LEARNED__STAGE1_FILE": str(stage1_policy),
                       "BRIAN_DELIBERATION__STORE_FILE": str(tmp_path / "users.sqlite3")}.items():
        monkeypatch.setenv(key, value)
    svc = DeliberationService(load_config(DeliberationConfig, "deliberation", profile="local"))
    svc.configure()
    svc.store.open()
    yield svc
    svc.store.close()


def test_an_answer_follows_the_persons_values_once_they_are_committed(service) -> None:
    before = service.policy_request(REQ, None)
    assert not before.personal  # nobody called ida is stored yet
    service.commit("ida", [Update("v", "Root", "[0]", "", 1.0)], {"games": 1}, None)
    after = service.policy_request(REQ, None)
    assert after.personal


def test_after_a_delete_the_person_is_answered_from_stage_1_again(service) -> None:
    service.commit("ida", [Update("v", "Root", "[0]", "", 1.0)], {"games": 1}, None)
    assert service.policy_request(REQ, None).personal
    assert service.users_request(UsersRequest(op="delete", user_id="ida"), None).ok
    assert not service.policy_request(REQ, None).personal


def test_a_state_that_only_looks_like_another_is_still_checked(service) -> None:
    service.policy_request(PolicyRequest(state={"match": 1}), None)
    with pytest.raises(ServeError):
        service.policy_request(PolicyRequest(state={"match": "1"}), None)


@pytest.mark.parametrize(("state", "emotion"), [
    ({"human_act": "ask_help", "face_up": 1, "user_state": "stressed"}, "happy"),  # stressed: happy
    ({"human_act": "flip", "face_up": 2, "match": 1, "user_state": "excited"}, "happy"),  # a match, excited
    ({"human_act": "flip", "face_up": 2, "match": 1, "user_state": "pleased"}, "neutral"),  # a match, calm
    ({"human_act": "flip", "face_up": 2, "match": 0, "user_state": "excited"}, "neutral"),  # excited, no match
])
def test_the_answer_carries_the_emotion_the_robot_would_show(service, state: dict, emotion: str) -> None:
    assert service.policy_request(PolicyRequest(state=state), None).emotion == emotion


def test_a_user_id_the_store_cannot_keep_is_refused_before_anything_is_done(service, monkeypatch) -> None:
    from common.messages.deliberation import GameRequest

    sent = []
    monkeypatch.setattr(service, "publish", lambda topic, msg, corr=None, robot=None: sent.append(msg))
    bad = "anna\x00"  # passes the message's checks (1-64 characters); the store refuses a NUL
    with pytest.raises(ServeError) as err:
        service.game_request(GameRequest(op="start", user_id=bad), None)
    assert err.value.code == "invalid" and "NUL" in str(err.value)
    assert service.brains[service.robot].game is None and sent == []  # no game half begun
    assert service.game_request(GameRequest(op="start", user_id="bob"), None).ok  # not stuck "busy"
    for call in (lambda: service.policy_request(PolicyRequest(user_id=bad, state={}), None),
                 lambda: service.users_request(UsersRequest(op="export", user_id=bad), None)):
        with pytest.raises(ServeError) as err:
            call()
        assert err.value.code == "invalid"


@pytest.mark.parametrize("text", ["{not json", '{"game_id": "g1"}'])
def test_a_saved_game_that_cannot_be_resumed_leaves_the_service_running(service, monkeypatch, text) -> None:
    import sqlite3

    from common.messages.deliberation import GameRequest

    service.commit("ida", [Update("v", "Root", "[0]", "", 1.0)], {"games": 1}, {"game_id": "g0"})
    service.store.close()
    conn = sqlite3.connect(service.store.path)
    conn.execute("UPDATE active_games SET state = ?", (text,))
    conn.commit()
    conn.close()
    service.on_start()  # the restart: resumes nothing, raises nothing
    brain = service.brains[service.robot]
    assert brain.game is None
    assert any("could not be resumed" in n for n in service.status_notes())
    assert service.store.load("ida").entries  # what ida learned is still there
    monkeypatch.setattr(service, "publish", lambda *a, **k: None)
    assert service.game_request(GameRequest(op="start", user_id="bob"), None).ok


def test_a_store_that_fails_as_the_greeting_is_committed_leaves_no_game_half_begun(service, monkeypatch) -> None:
    from common.messages.deliberation import GameRequest
    from services.deliberation.store import StoreError

    sent = []
    monkeypatch.setattr(service, "publish", lambda topic, msg, corr=None, robot=None: sent.append(msg))

    def locked(*args, **kwargs):
        raise StoreError("users.sqlite3: database is locked")

    working = service.store.commit_update
    monkeypatch.setattr(service.store, "commit_update", locked)
    with pytest.raises(StoreError):
        service.game_request(GameRequest(op="start", user_id="ida"), None)
    assert service.brains[service.robot].game is None
    assert [getattr(m, "event", None) for m in sent] == []  # never stored, so never announced
    calls = []

    def second_fails(*args, **kwargs):  # the game is stored, then the greeting's commit fails
        calls.append(1)
        if len(calls) > 1:
            raise StoreError("users.sqlite3: database is locked")
        return working(*args, **kwargs)
    monkeypatch.setattr(service.store, "commit_update", second_fails)
    with pytest.raises(StoreError):
        service.game_request(GameRequest(op="start", user_id="ida"), None)
    assert service.brains[service.robot].game is None
    assert [getattr(m, "event", None) for m in sent] == ["started", "ended"]
    assert service.store.active_game(service.robot) is None  # not resumed after a restart either
    monkeypatch.setattr(service.store, "commit_update", working)  # the lock is gone
    assert service.game_request(GameRequest(op="start", user_id="bob"), None).ok  # not stuck "busy"
