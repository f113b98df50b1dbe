"""The simulated world shows its board to a vision process the moment it (re)starts.

A camera sees the table all the time; the simulated one only gets the world's board when it
changes. A vision process restarted after the last change (late in a game, or after the
person has finished) would otherwise never see the board, and the game would never end.
"""

from __future__ import annotations

import os
import signal

from common import topics


def test_a_restarted_vision_is_shown_the_board_at_once(system_factory) -> None:
    system = system_factory(services=["sim", "vision"], restart=True).start(record=(topics.SIM_BOARD,))
    shown = len(system.messages(topics.SIM_BOARD))  # boards sent at start-up may precede our subscription
    old = system.supervisor.pid("vision")
    os.kill(old, signal.SIGKILL)  # no game is playing: the board does not change by itself
    system.wait_for(lambda: "vision" not in system.alive, 15, "vision's token to go")
    system.wait_for(lambda: "vision" in system.alive, 30, "vision to come back")
    system.wait_for(lambda: len(system.messages(topics.SIM_BOARD)) > shown, 10, "the board shown again")
