"""User-state fusion (paper Table 1, reconstructed) and the robot's emotion FSM (paper section 4.4)."""

from __future__ import annotations

import itertools

import pytest

from services.deliberation.emotion import RobotEmotion
from services.deliberation.user_state import UserStateRule, fuse

RULE = UserStateRule()
BEHAVIOURS = ["celebrate", "encourage", "instruct.flip_back", "instruct.reengage", "help.recall", "clarify.repeat"]
USER_STATES = ["excited", "pleased", "neutral", "stressed"]


# ------------------------------------------------------------------ Table 1


@pytest.mark.parametrize(
    ("arousal", "matched", "state"),
    [
        ("high", True, "excited"),  # text-supported
        ("high", False, "stressed"),  # text-supported
        ("low", True, "pleased"),  # inferred
        ("low", False, "neutral"),  # inferred
    ],
)
def test_each_cell_of_table_1(arousal: str, matched: bool, state: str) -> None:
    assert fuse(arousal, matched, RULE) == state


@pytest.mark.parametrize("matched", [True, False])
def test_unknown_arousal_reads_as_low(matched: bool) -> None:
    assert fuse("unknown", matched, RULE) == fuse("low", matched, RULE)
    assert fuse("unknown", matched, RULE) == ("pleased" if matched else "neutral")


def test_before_the_first_round_performance_counts_as_no_match_by_default() -> None:
    assert fuse("high", None, RULE) == "stressed"
    assert fuse("low", None, RULE) == "neutral"
    assert fuse("unknown", None, RULE) == "neutral"


def test_the_before_first_round_fallback_is_configurable() -> None:
    rule = UserStateRule(before_first_round="matched")
    assert fuse("high", None, rule) == "excited"
    assert fuse("low", None, rule) == "pleased"


def test_the_table_is_data_a_replacement_rule_is_followed() -> None:
    rule = UserStateRule(low_matched="neutral", low_unmatched="stressed")
    assert fuse("low", True, rule) == "neutral"
    assert fuse("low", False, rule) == "stressed"
    assert fuse("high", True, rule) == "excited"


def test_the_four_states_are_all_reachable_and_distinct() -> None:
    states = {fuse(a, m, RULE) for a, m in itertools.product(["high", "low"], [True, False])}
    assert states == set(USER_STATES)


# ------------------------------------------------------------------ emotion FSM


@pytest.mark.parametrize("behaviour", BEHAVIOURS)
@pytest.mark.parametrize(("after_match", "repeated"), list(itertools.product([False, True], repeat=2)))
def test_a_stressed_user_makes_the_robot_happy_whatever_it_does(behaviour: str, after_match: bool, repeated: bool) -> None:
    emo = RobotEmotion(state="sad")
    assert emo.next("stressed", behaviour, after_match=after_match, repeated_after_wait=repeated) == "happy"
    assert emo.state == "happy"


@pytest.mark.parametrize("repeated", [False, True])
def test_a_match_while_the_user_is_excited_makes_the_robot_happy(repeated: bool) -> None:
    emo = RobotEmotion()
    assert emo.next("excited", "celebrate", after_match=True, repeated_after_wait=repeated) == "happy"


@pytest.mark.parametrize("user", ["pleased", "neutral"])
def test_a_match_while_the_user_is_not_excited_leaves_the_robot_neutral(user: str) -> None:
    assert RobotEmotion().next(user, "celebrate", after_match=True) == "neutral"


def test_excitement_without_a_match_does_not_make_the_robot_happy() -> None:
    assert RobotEmotion().next("excited", "instruct.flip_cards") == "neutral"


@pytest.mark.parametrize("user", ["excited", "pleased", "neutral"])
def test_repeating_an_instruction_after_a_long_wait_makes_the_robot_sad(user: str) -> None:
    assert RobotEmotion().next(user, "instruct.reengage", repeated_after_wait=True) == "sad"


@pytest.mark.parametrize("user", ["excited", "pleased", "neutral"])
@pytest.mark.parametrize("behaviour", BEHAVIOURS)
def test_in_every_other_case_the_robot_is_neutral(user: str, behaviour: str) -> None:
    assert RobotEmotion(state="happy").next(user, behaviour) == "neutral"


def test_help_is_given_in_a_neutral_state_and_a_disengaged_instruction_in_a_sad_one() -> None:
    # the paper's Figure 4 examples (b) and (c)
    emo = RobotEmotion()
    assert emo.next("neutral", "instruct.reengage", repeated_after_wait=True) == "sad"
    assert emo.next("neutral", "help.localise") == "neutral"


def test_transitions_count_only_changes_of_emotion() -> None:
    emo = RobotEmotion()
    emo.next("neutral", "help.recall")  # neutral -> neutral
    emo.next("stressed", "encourage")  # -> happy
    emo.next("stressed", "encourage")  # happy -> happy
    emo.next("neutral", "instruct.reengage", repeated_after_wait=True)  # -> sad
    emo.next("neutral", "help.recall")  # -> neutral
    assert emo.transitions == 3 and emo.state == "neutral"
