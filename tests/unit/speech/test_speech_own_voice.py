"""OwnVoice: the spans of wall time in which the robot's loudspeaker was playing."""

from __future__ import annotations

import pytest

from common.messages.actuation import ActionStatus
from services.speech.own_voice import OwnVoice

S = 1_000_000_000  # ns per second


def started(cid: str, start_s: float, audio_s: float | None) -> ActionStatus:
    return ActionStatus(command_id=cid, status="started", utterance="Well done!", t_ns=int(start_s * S),
                        audio_s=audio_s, audio_start_ns=int(start_s * S) if audio_s is not None else None)


def ended(cid: str, at_s: float, status: str = "completed") -> ActionStatus:
    return ActionStatus(command_id=cid, status=status, t_ns=int(at_s * S))  # type: ignore[arg-type]


def test_a_span_lasts_the_audio_in_wall_time_plus_the_echo() -> None:
    ov = OwnVoice(time_scale=2.0, tail_s=0.4)  # 4 world s of audio = 2 wall s; echo 0.2 wall s
    ov.on_action(started("a", 10.0, 4.0))
    assert ov.spans() == [(10 * S, int(12.2 * S))]
    assert ov.overlap(10 * S, 12 * S) == pytest.approx(1.0)
    assert ov.overlap(11 * S, 13 * S) == pytest.approx(0.6)
    assert ov.overlap(13 * S, 14 * S) == 0.0


def test_an_interrupted_behaviour_ends_its_span_when_the_voice_stopped() -> None:
    ov = OwnVoice(time_scale=1.0, tail_s=0.0)
    ov.on_action(started("a", 0.0, 10.0))
    ov.on_action(ended("a", 3.0, "interrupted"))
    assert ov.spans() == [(0, 3 * S)]
    assert ov.overlap(4 * S, 6 * S) == 0.0


def test_an_end_never_lengthens_a_span_and_unknown_ids_are_ignored() -> None:
    ov = OwnVoice(time_scale=1.0, tail_s=0.0)
    ov.on_action(started("a", 0.0, 2.0))
    ov.on_action(ended("a", 5.0))
    ov.on_action(ended("nobody", 1.0, "failed"))
    assert ov.spans() == [(0, 2 * S)]


def test_a_behaviour_without_speech_opens_no_span() -> None:
    ov = OwnVoice(time_scale=1.0, tail_s=0.3)
    ov.on_action(started("g", 0.0, None))
    ov.on_action(started("z", 0.0, 0.0))
    assert ov.spans() == [] and ov.overlap(0, S) == 0.0


def test_overlapping_spans_are_not_counted_twice() -> None:
    ov = OwnVoice(time_scale=1.0, tail_s=0.0)
    ov.on_action(started("a", 0.0, 2.0))
    ov.on_action(started("b", 1.0, 2.0))
    assert ov.overlap(0, 4 * S) == pytest.approx(0.75)


def test_an_instant_counts_as_covered_inside_a_span() -> None:
    ov = OwnVoice(time_scale=1.0, tail_s=0.0)
    ov.on_action(started("a", 1.0, 1.0))
    assert ov.overlap(int(1.5 * S), int(1.5 * S)) == 1.0
    assert ov.overlap(3 * S, 3 * S) == 0.0


def test_only_the_newest_spans_are_kept() -> None:
    ov = OwnVoice(time_scale=1.0, tail_s=0.0, keep=2)
    for i in range(4):
        ov.on_action(started(str(i), 10.0 * i, 1.0))
    assert [a // S for a, _ in ov.spans()] == [20, 30]


def test_the_time_scale_must_be_positive() -> None:
    with pytest.raises(ValueError, match="time_scale"):
        OwnVoice(time_scale=0.0, tail_s=0.0)


def test_a_real_rooms_echo_lasts_its_own_time_whatever_the_time_scale() -> None:
    ov = OwnVoice(time_scale=8.0, tail_s=0.3, room=True)  # a microphone: the echo is physics
    ov.on_action(started("a", 10.0, 4.0))  # 4 world s = 0.5 wall s at 8x
    assert ov.spans() == [(10 * S, int(10.8 * S))]  # + 0.3 wall s, not 0.3 / 8
