"""Deliberation lost mid-game: finish the sentence, one short neutral line, then wait."""

from __future__ import annotations

from tests.unit.actuation.conftest import cmd

LONG = "Hi, my name is Brian. I am glad you want to play the memory game with me. Let's start."


def test_losing_deliberation_mid_sentence_finishes_it_says_the_pause_line_once_and_waits(rig_factory) -> None:
    rig = rig_factory(time_scale=100, driver="virtual")
    rig.game("started")
    rig.send(cmd("a", LONG, emotion="sad", gesture="wave"))
    rig.send(cmd("b", "You will not hear this."))
    rig.pump_until(lambda: rig.status("a", "started"))
    rig.svc.on_peer("deliberation", False)

    assert rig.statuses("b") == ["interrupted"] and rig.status("b", "interrupted").error == "deliberation is gone"
    assert rig.statuses("a") == ["started"]  # not cut off
    rig.pump_until(lambda: rig.ended("actuation-pause-1"))
    assert rig.statuses("a") == ["started", "completed"]
    pause = rig.status("actuation-pause-1", "started")
    assert (pause.behaviour, pause.emotion, pause.gesture) == ("safety.pause", "neutral", "none")
    assert pause.utterance == rig.svc.settings.pause_line and pause.audio_s > 1.0
    assert rig.statuses("actuation-pause-1") == ["started", "completed"]
    assert [a.command_id for a in rig.actions()].index("actuation-pause-1") > [a.command_id for a in rig.actions()].index("a")

    rig.svc.on_peer("deliberation", False)  # a repeated notice changes nothing
    assert rig.idle()  # nothing queued, nothing scheduled: the robot waits silently
    assert rig.frames()[-1].speaking is False and rig.frames()[-1].emotion == "neutral"
    assert any("deliberation is gone" in n for n in rig.svc.status_notes())


def test_deliberation_back_then_gone_again_gets_one_more_pause_line(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)
    rig.game("started")
    rig.svc.on_peer("deliberation", False)
    rig.pump_until(lambda: rig.ended("actuation-pause-1"))
    rig.svc.on_peer("deliberation", True)
    assert not any("deliberation is gone" in n for n in rig.svc.status_notes())
    rig.send(cmd("a", "Back to the game."))
    rig.pump_until(lambda: rig.ended("a"))
    rig.svc.on_peer("deliberation", False)
    rig.pump_until(lambda: rig.ended("actuation-pause-2"))
    assert rig.idle()
    assert [a.command_id for a in rig.actions() if a.status == "started"] == [
        "actuation-pause-1", "a", "actuation-pause-2"]


def test_losing_deliberation_outside_a_game_with_nothing_to_do_says_nothing(rig_factory) -> None:
    rig = rig_factory(time_scale=1000)
    rig.game("started")
    rig.game("ended")
    rig.svc.on_peer("deliberation", False)
    assert rig.actions() == [] and rig.idle()


def test_a_stop_during_the_pause_line_silences_it(rig_factory) -> None:
    rig = rig_factory(time_scale=1)
    rig.game("started")
    rig.svc.on_peer("deliberation", False)
    rig.pump_until(lambda: rig.status("actuation-pause-1", "started"))
    rig.stop("operator")
    assert rig.statuses("actuation-pause-1") == ["started", "interrupted"] and rig.idle()


def test_deliberation_back_before_the_pause_line_began_means_it_is_never_said(rig_factory) -> None:
    rig = rig_factory(time_scale=100)
    rig.game("started")
    rig.send(cmd("a", LONG))
    rig.pump_until(lambda: rig.status("a", "started"))
    rig.svc.on_peer("deliberation", False)  # gone while "a" is being said: the pause line waits behind it
    rig.svc.on_peer("deliberation", True)  # and back before "a" ends
    rig.send(cmd("b", "Now, where were we?"))
    rig.pump_until(lambda: rig.ended("b"))
    said = [a.command_id for a in rig.actions() if a.status == "started"]
    assert said == ["a", "b"]  # no "let's take a short break" between them
    assert rig.statuses("actuation-pause-1") == ["interrupted"]
    assert rig.status("actuation-pause-1", "interrupted").error == "deliberation is back"
