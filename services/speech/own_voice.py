"""The robot's own voice: when it was speaking, so the recogniser can ignore what it heard of itself.

A microphone on the robot hears the robot's loudspeaker, and grammar recognition forces what it
hears into the grammar: "Please answer yes or no" comes out as a "yes". Actuation reports each
behaviour's speech on ``actuation/actions``: ``audio_start_ns`` (wall time of the first sample)
and ``audio_s`` (its length in world seconds) when it starts, and an end status whose ``t_ns`` is
when the voice stopped (early, when interrupted). :class:`OwnVoice` keeps those spans in wall
time, each extended by the room's echo (``tail_s``), and tells how much of an utterance fell
inside them. This is half-duplex on purpose: a person talking over the robot is not heard either,
which is how the paper's robot worked (it listened only after speaking).
"""

from __future__ import annotations

from collections import OrderedDict

from common.messages.actuation import ActionStatus

_ENDS = ("completed", "interrupted", "failed")


class OwnVoice:
    """Spans of wall time in which the robot's loudspeaker was playing."""

    def __init__(self, time_scale: float, tail_s: float, keep: int = 64, room: bool = False) -> None:
        """Args:
        time_scale: World seconds per wall second (``audio_s`` is in world seconds).
        tail_s: Echo and reverberation after the last sample: world seconds, or wall seconds
            with ``room`` (a real room's echo does not run faster under the time scale).
        keep: Spans remembered (the newest); older ones are forgotten.
        room: The audio is a microphone's in a real room.
        """
        if time_scale <= 0:
            raise ValueError(f"time_scale must be positive, got {time_scale}")
        self.time_scale = time_scale
        self.tail_ns = int(tail_s * 1e9) if room else int(tail_s / time_scale * 1e9)
        self.keep = keep
        self._spans: OrderedDict[str, list[int]] = OrderedDict()

    def on_action(self, msg: ActionStatus) -> None:
        """Take one action report: a start with audio opens a span, an end closes it early if need be."""
        if msg.status == "started":
            if msg.audio_start_ns is None or not msg.audio_s:
                return
            end = msg.audio_start_ns + int(msg.audio_s / self.time_scale * 1e9)
            self._spans[msg.command_id] = [msg.audio_start_ns, end]
            self._spans.move_to_end(msg.command_id)
            while len(self._spans) > self.keep:
                self._spans.popitem(last=False)
        elif msg.status in _ENDS:
            span = self._spans.get(msg.command_id)
            if span is not None:
                span[1] = max(span[0], min(span[1], msg.t_ns))

    def spans(self) -> list[tuple[int, int]]:
        """The remembered spans, echo included, as (start_ns, end_ns), oldest first."""
        return [(a, b + self.tail_ns) for a, b in self._spans.values()]

    def overlap(self, start_ns: int, end_ns: int) -> float:
        """The share (0-1) of ``[start_ns, end_ns]`` during which the robot was speaking or echoing.

        An utterance of no length counts as covered when its instant is inside a span.
        """
        if end_ns < start_ns:
            start_ns, end_ns = end_ns, start_ns
        merged: list[list[int]] = []
        for a, b in sorted(self.spans()):
            if merged and a <= merged[-1][1]:
                merged[-1][1] = max(merged[-1][1], b)
            else:
                merged.append([a, b])
        if end_ns == start_ns:
            return 1.0 if any(a <= start_ns <= b for a, b in merged) else 0.0
        covered = sum(max(0, min(b, end_ns) - max(a, start_ns)) for a, b in merged)
        return covered / (end_ns - start_ns)
