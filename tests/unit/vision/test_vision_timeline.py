"""The simulated camera's timeline: live at 1x, never blind to a short scene under a time scale."""

from __future__ import annotations

import random
from types import SimpleNamespace

from services.vision.render.timeline import SceneTimeline

MS = 1_000_000


def board(name: str, hand: bool = False) -> SimpleNamespace:
    return SimpleNamespace(name=name, occluded=[3] if hand else [])


def run(tl: SceneTimeline, boards: list[tuple[int, SimpleNamespace]], ticks: range) -> list:
    """Feed the boards due at each tick, then take the tick's shot; returns (tick, shot) pairs."""
    shots, k = [], 0
    for now in ticks:
        while k < len(boards) and boards[k][0] <= now:
            tl.add_board(boards[k][1], boards[k][0])
            k += 1
        shot = tl.next_shot(now)
        if shot is not None:
            shots.append((now, shot))
    return shots


def test_at_time_scale_one_every_frame_is_live() -> None:
    tl = SceneTimeline(period_ns=100 * MS, frames_per_scene=5)
    shots = run(tl, [(0, board("a")), (450 * MS, board("b", hand=True)), (1050 * MS, board("b"))],
                range(0, 3000 * MS, 100 * MS))
    assert all(s.t_ns == now and not s.catch_up for now, s in shots)
    assert [s.board.name for _, s in shots][:5] == ["a"] * 5


def test_under_a_time_scale_a_short_scene_is_filmed_afterwards_at_its_own_instants() -> None:
    # 10 world fps at 8x is a 12.5 ms period; the service analyses a frame every 33 ms.
    tl = SceneTimeline(period_ns=12_500_000, frames_per_scene=5, hand_frames=2)
    boards = [(0, board("a")), (100 * MS, board("b", hand=True)), (175 * MS, board("b")), (250 * MS, board("c"))]
    shots = run(tl, boards, range(0, 600 * MS, 33 * MS))
    times = [s.t_ns for _, s in shots]
    assert times == sorted(times)
    seen = [s.board.name + ("*" if s.board.occluded else "") for _, s in shots]
    assert seen.count("b*") >= 2  # the hand over the moved card, seen at least twice
    assert seen.count("b") >= 5  # the 75 ms clear view of b: 6 periods of a real camera, capped at 5
    late = [s for _, s in shots if s.catch_up]
    assert late and all(s.t_ns < 250 * MS for s in late)  # only scenes that had ended, never "c"
    assert seen[-1] == "c" and not shots[-1][1].catch_up  # and then live again
    assert tl.catch_up_frames == len(late)


def test_a_scene_shorter_than_one_camera_period_gets_one_frame() -> None:
    tl = SceneTimeline(period_ns=100 * MS, frames_per_scene=5)
    shots = run(tl, [(0, board("a")), (1000 * MS, board("blink")), (1030 * MS, board("c"))],
                range(0, 3000 * MS, 250 * MS))
    assert [s.board.name for _, s in shots].count("blink") == 1


def test_scenes_that_ended_too_long_ago_are_skipped_so_the_lag_stays_bounded() -> None:
    tl = SceneTimeline(period_ns=10 * MS, frames_per_scene=5, max_lag_ns=300 * MS)
    boards = [(t * 40 * MS, board(f"s{t}")) for t in range(60)]  # a new scene every 4 periods, for 2.4 s
    shots = run(tl, boards, range(0, 3000 * MS, 50 * MS))
    lags = [now - s.t_ns for now, s in shots]
    assert max(lags) <= 300 * MS + 50 * MS
    assert tl.skipped_scenes > 0


def test_a_board_that_arrives_after_its_instant_was_filmed_starts_after_the_last_frame() -> None:
    tl = SceneTimeline(period_ns=100 * MS)
    tl.add_board(board("a"), 0)
    tl.next_shot(500 * MS)
    filed = tl.add_board(board("b"), 450 * MS)
    assert filed == 500 * MS + 1
    assert tl.next_shot(600 * MS).board.name == "b"


def test_passing_hands_are_seeded_and_come_at_about_the_configured_rate() -> None:
    def hands(seed: int) -> list:
        tl = SceneTimeline(period_ns=100 * MS, passing_mean_gap_ns=2000 * MS, passing_ns=500 * MS,
                           grid_mm=(40, 40, 328, 328), rng=random.Random(seed))
        tl.add_board(board("a"), 0)
        shots = run(tl, [], range(0, 120_000 * MS, 100 * MS))
        assert any(s.passing for _, s in shots)
        return [(h.start_ns, h.target_mm) for h in {p for _, s in shots for p in s.passing}]

    a, b = hands(1), hands(1)
    assert sorted(a) == sorted(b)
    assert 30 <= len(a) <= 70  # 120 s at one every 2.5 s (gap + duration)
    assert sorted(hands(2)) != sorted(a)


YEAR = 365 * 24 * 3600 * 1000 * MS


def _with_passing_hands(**kw) -> SceneTimeline:
    return SceneTimeline(period_ns=100 * MS, max_lag_ns=300 * MS, passing_mean_gap_ns=2000 * MS, passing_ns=500 * MS,
                         **kw)


def test_a_board_stamped_long_before_the_clock_is_filed_at_the_oldest_instant_still_filmed() -> None:
    tl = _with_passing_hands()
    assert tl.add_board(board("a"), 0, now=YEAR) == YEAR - 300 * MS  # 1970 (t_ns=0) seen a year later
    assert tl.misstamped_boards == 1
    assert tl.next_shot(YEAR).board.name == "a"
    assert tl.passing_hands <= 2  # hands drawn for the lag window only, not for a year (that never returned)
    assert tl.add_board(board("b"), YEAR + 50 * MS, now=YEAR + 50 * MS) == YEAR + 50 * MS
    shots = [tl.next_shot(YEAR + k * 100 * MS) for k in range(1, 6)]
    assert shots[-1].board.name == "b" and not shots[-1].catch_up and tl.misstamped_boards == 1


def test_a_board_stamped_far_after_the_clock_is_filed_now_and_later_boards_still_come() -> None:
    tl = _with_passing_hands()
    tl.add_board(board("a"), 0, now=0)
    tl.next_shot(0)
    assert tl.add_board(board("b"), YEAR, now=100 * MS) == 100 * MS
    assert tl.next_shot(100 * MS).board.name == "b"
    tl.add_board(board("c"), 150 * MS, now=150 * MS)
    assert tl.next_shot(200 * MS).board.name == "c"  # not held back until a year from now
    assert tl.misstamped_boards == 1


def test_a_clock_that_jumps_a_day_ahead_costs_no_more_hands_than_the_lag_window() -> None:
    tl = _with_passing_hands()
    tl.add_board(board("a"), 0, now=0)
    tl.next_shot(0)
    assert tl.next_shot(YEAR // 365).board.name == "a"
    assert tl.passing_hands <= 2
