"""Stress, excitement, the ground-truth user state and the heart rate they drive."""

from __future__ import annotations

import statistics

import pytest

from common.game import FlipUp
from common.sim import RobotAct, SimulatedPerson, load_profile


def _is_second_flip(person: SimulatedPerson, act) -> bool:
    return (
        isinstance(act.move, FlipUp) and bool(person.rounds) and person.rounds[-1].t_second == act.t
    )


def test_stress_rises_after_each_mismatch_and_eases_after_a_match(make_person) -> None:
    rises = eases = 0
    for seed in range(20):
        person, board = make_person(seed=seed)
        while not board.is_over:
            due = person.next_due()
            before = person.stress_at(due)
            acts = person.step(due)
            if any(_is_second_flip(person, a) for a in acts):
                if person.last_round_matched:
                    assert person.stress < before
                    assert person.excitement > 0.5
                    eases += 1
                else:
                    assert person.stress > before
                    rises += 1
    assert rises > 100 and eases == 20 * 8


def test_the_state_before_any_round_is_neutral(make_person) -> None:
    person, _ = make_person(seed=0)
    assert person.last_round_matched is None
    assert person.true_state(0.0) == "neutral"


def test_true_state_crosses_arousal_with_the_last_round(make_person, until) -> None:
    # Long thinking gives time for excitement to fade before the next round.
    person, _ = make_person(seed=2, think_time_s={"median_s": 40.0, "sigma": 0.0}, idle_prob=0.0)
    act = until(person, lambda a: _is_second_flip(person, a) and person.last_round_matched)[-1]
    assert person.true_state(act.t) == "excited"
    assert person.true_state(act.t + 30.0) == "pleased"

    person, _ = make_person(seed=2, stress_gain_mismatch=0.9, idle_prob=0.0)
    act = until(person, lambda a: _is_second_flip(person, a) and not person.last_round_matched)[-1]
    assert person.true_state(act.t) == "stressed"
    assert person.true_state(act.t + 300.0) == "neutral"


def test_stress_and_excitement_add_up_to_one_arousal(make_person) -> None:
    """Either alone below its threshold, together above it: the person is aroused, as their
    heart rate (which adds both) says; neither is enough alone."""
    person, _ = make_person(seed=0, initial_stress=0.0)
    p = person.profile
    aff = person._affect  # the latent levels are set directly to probe the rule
    aff._rebase(0.0, 0.8 * p.stress_threshold, 0.8 * p.excitement_threshold, False)
    assert person.high_arousal_at(0.0) and person.true_state(0.0) == "stressed"
    aff._rebase(0.0, 0.8 * p.stress_threshold, 0.0, False)
    assert not person.high_arousal_at(0.0) and person.true_state(0.0) == "neutral"
    aff._rebase(0.0, 0.0, 1.01 * p.excitement_threshold, False)
    assert person.high_arousal_at(0.0)
    # On the boundary the arousal-driven heart-rate rise is the same whatever the mix.
    k = p.hr_arousal_exponent
    rise_s = p.stress_hr_gain_bpm * p.stress_threshold**k
    rise_x = p.excitement_hr_gain_bpm * p.excitement_threshold**k
    assert rise_s == pytest.approx(rise_x, abs=0.25)
    aff._rebase(0.0, p.stress_threshold * 0.5 ** (1 / k), p.excitement_threshold * 0.5 ** (1 / k), False)
    assert person.arousal_rise_at(0.0) == pytest.approx((rise_s + rise_x) / 2)


def _spells(states: list[str], hrs: list[float | None]) -> dict[str, list[float]]:
    """Sensor readings from the second half of each spell of >= 10 s in one state class."""
    out: dict[str, list[float]] = {"stressed": [], "calm": []}
    start = 0
    for i in range(1, len(states) + 1):
        if i == len(states) or states[i] != states[start]:
            if states[start] in out and i - start >= 20:
                out[states[start]] += [h for h in hrs[(start + i) // 2 : i] if h is not None]
            start = i
    return out


def test_heart_rate_is_higher_in_stressed_spells_than_calm_ones(make_person) -> None:
    stressed: list[float] = []
    calm: list[float] = []
    for seed in range(50):
        person, board = make_person(seed=seed)
        states: list[str] = []
        hrs: list[float | None] = []
        t = 0.0
        while not board.is_over:
            due = person.next_due()
            while t < due:
                hrs.append(person.heart_rate(t))
                state = person.true_state(t)
                states.append("calm" if state in {"neutral", "pleased"} else state)
                t += 0.5
            person.step(due)
        spells = _spells(states, hrs)
        stressed += spells["stressed"]
        calm += spells["calm"]
    assert len(stressed) > 500 and len(calm) > 500
    assert statistics.mean(stressed) - statistics.mean(calm) > 5.0


def test_heart_rate_at_rest_is_near_the_resting_rate(make_person) -> None:
    profile = load_profile("default")
    means = []
    for seed in range(10):
        person, _ = make_person(seed=seed)
        readings = [person.heart_rate(-30.0 + 0.5 * i) for i in range(60)]
        means.append(statistics.mean(r for r in readings if r is not None))
    assert statistics.mean(means) == pytest.approx(profile.resting_hr_bpm, abs=3.0)


def test_dropouts_and_spikes_come_at_the_profile_rates(make_person) -> None:
    person, _ = make_person(seed=1, dropout_rate=0.05, spike_rate=0.02)
    n = 20000
    none = spikes = 0
    for i in range(n):
        reading = person.heart_rate(-n * 0.5 + i * 0.5)
        if reading is None:
            none += 1
        elif abs(reading - person.true_heart_rate) > 20:
            spikes += 1
    assert none / n == pytest.approx(0.05, abs=0.006)
    assert spikes / (n - none) == pytest.approx(0.02, abs=0.004)


def test_sampling_the_heart_rate_out_of_order_does_not_fail(make_person) -> None:
    person, _ = make_person(seed=1, dropout_rate=0.0)
    assert person.heart_rate(10.0) is not None
    assert person.heart_rate(5.0) is not None


def _stress_after(make_person, profile: str, behaviour: str, seed: int) -> tuple[float, float]:
    person, _ = make_person(profile, seed, stress_gain_mismatch=0.6, idle_prob=0.0)
    while person.stress < 0.4:
        person.step(person.next_due())
    now = person.clock
    before = person.stress_at(now)
    person.hear(RobotAct(behaviour), now, 3.0)
    return before, person.stress_at(now)


@pytest.mark.parametrize(
    ("profile", "preferred", "other"),
    [
        ("relieved_by_help", "help.recall", "encourage"),
        ("relieved_by_help", "help.localise", "instruct.flip_back"),
        ("relieved_by_instruction", "instruct.flip_back", "help.localise"),
        ("relieved_by_encouragement", "encourage", "instruct.reengage"),
    ],
)
def test_stress_falls_most_after_the_preferred_behaviour_family(
    make_person, profile, preferred, other
) -> None:
    for seed in range(5):
        before, after_preferred = _stress_after(make_person, profile, preferred, seed)
        before_other, after_other = _stress_after(make_person, profile, other, seed)
        assert before == before_other
        assert before - after_preferred > 2 * (before - after_other) > 0


def test_a_relieved_by_help_person_is_calmer_when_the_robot_helps_after_mismatches(
    make_person,
) -> None:
    def mean_stress(behaviour: str) -> float:
        levels = []
        for seed in range(15):
            person, board = make_person("relieved_by_help", seed, idle_prob=0.0)
            while not board.is_over:
                due = person.next_due()
                for act in person.step(due):
                    if _is_second_flip(person, act) and not person.last_round_matched:
                        person.hear(RobotAct(behaviour), act.t + 0.5, 3.0)
                levels.append(person.stress)
        return statistics.mean(levels)

    assert mean_stress("help") < mean_stress("encourage") - 0.05


def test_unknown_behaviours_are_tolerated_and_relieve_only_by_family(make_person, play) -> None:
    person, board = make_person(seed=3)
    person.step(person.next_due())
    now = person.clock
    before = person.stress_at(now)
    person.hear(RobotAct("dance.tango", cell=99, face=-1), now, 2.0)
    person.hear(RobotAct("help.localise", cell=99, face=-1), now, 2.0)
    relief = person.profile.relief
    assert person.stress_at(now) == pytest.approx(before * (1 - relief["help"]))
    person.hear(RobotAct("instruct.juggle"), now, 1.0)
    assert person.stress_at(now) == pytest.approx(
        before * (1 - relief["help"]) * (1 - relief["instruct"])
    )
    play(person, board)
    assert board.is_over


def test_idle_spells_raise_stress(make_person) -> None:
    person, _ = make_person(
        seed=0, idle_prob=1.0, idle_duration_s={"median_s": 120.0, "sigma": 0.0}
    )
    assert person.activity == "idle"
    assert person.stress_at(100.0) > person.stress_at(0.0) + 0.15
