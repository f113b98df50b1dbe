"""Vision benchmark: the SIFT card detector on rendered 640x480 frames, on the default deck and on a
deck held out from tuning.

Run ``python -m benchmarks.vision`` (``--quick`` for a smoke run). Everything is seeded; frames
are rendered by ``services.vision.render`` (perspective from random camera poses, lighting
gradient, blur, sensor noise, JPEG) and analysed on one core (``cv2.setNumThreads(1)``; times
are the thread's CPU time, so other load on the machine does not inflate them; wall times are
given beside).

1. **Still trials** (the paper's Tables 5 and 6; then again with glare and camera shake): game-like boards (0, 1 or 2 cards face up, a
   few pairs removed), each seen once from a random camera pose, every cell analysed afresh
   (as ``brian vision detect`` does). ``identity_accuracy`` = face-up cards given their right
   face; ``cell_accuracy`` = cells given the right state (and face), ``cells_misread`` those given
   a wrong one (rather than reported occluded, "cannot see"); ``count_accuracy`` =
   frames with the right number of face-up cards, also per true count (Table 6); the same
   identity figure per grid cell (Table 5, at least ten face-up trials per cell). The same
   boards with a hand over them give ``occluded_recall`` (cells at least half under the hand
   reported occluded) and ``hidden_wrong`` (those reported with a wrong state or face).
2. **Filmed games**: the simulated person plays whole games; the renderer films them at the
   demo's speed (time scale 8, at most 30 analysed wall frames per second) with the moves'
   hands and hands passing over the board; the change-driven analyser and the multi-frame
   tracker turn the frames into events. ``false_events_per_game`` / ``missed_events_per_game``
   compare the events with the moves; ``ms_per_frame_p50`` / ``p95`` are per analysed frame.
   ``identity_accuracy_stream`` is the per-frame identity on hand-free frames, counting the frame
   just after a hand, where the change-driven analyser has not looked yet, as a miss.
3. **Camera rate**: one game per deck filmed live at 15 frames per world second at time scale 1,
   the rate a real webcam is analysed at: ``ms_per_frame_p50_live``.
4. **Glare** (a lamp reflected off the table, in every trial, no shake): still boards from random
   poses with a glare spot of strength 0.2-0.5, every cell analysed afresh: ``empty_recall`` =
   bare-mat cells read empty, ``cards_read_empty`` = cards taken for bare mat (never wanted);
   and games filmed at 8x under glare 0.35 (exact / played, ``pair_matched`` events missed).

The last line printed is one JSON object with every figure.
"""

from __future__ import annotations

import argparse
import difflib
import json
import random
import statistics
import sys
import time
from collections import Counter
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from benchmarks._util import machine_info, percentile
from common.game import N_CELLS
from services.vision.analyser import FrameAnalyser
from services.vision.board import BoardLayout, BoardPose
from services.vision.config import RendererSettings, VisionSettings
from services.vision.decks import Deck, resolve_deck
from services.vision.filming import film_game
from services.vision.keypoints import KeypointDB, cached_db
from services.vision.render.camera import CameraPose
from services.vision.render.hand import hand_polygons
from services.vision.render.scene import BoardRenderer, Scene

DECKS = ("default", "heldout")
_EXPECT = {"face_down": "face_down", "face_up": "face_up", "removed": "empty"}
BARS = {"identity_accuracy": 0.99, "count_accuracy": 0.99, "false_events_per_game": 0.0, "ms_per_frame_p50": 33.0}


def random_pose(rng: random.Random, hard: bool = False) -> RendererSettings:
    """A camera somewhere around the table, looking at the board, with the whole mat in view.

    ``hard`` adds, as the research prototype did, a lamp's glare spot in 20 % of the trials and
    camera-shake motion blur (3-7 px) in 15 %.
    """
    layout = BoardLayout()
    kw = dict(tilt_deg=rng.uniform(8, 38), yaw_deg=rng.choice((0, 90, 180, 270)) + rng.uniform(-20, 20),
              roll_deg=rng.uniform(-5, 5), light_gradient=rng.uniform(0.15, 0.6), vignette=rng.uniform(0.1, 0.35),
              colour_cast=rng.uniform(0.0, 0.08), brightness=rng.uniform(0.8, 1.15), blur_sigma=rng.uniform(0.5, 1.3),
              noise_sigma=rng.uniform(2, 7), jpeg_quality=rng.randint(55, 90), jitter_deg=rng.uniform(1, 6))
    if hard:
        kw.update(glare=rng.uniform(0.3, 0.6) if rng.random() < 0.2 else 0.0,
                  shake_prob=1.0 if rng.random() < 0.15 else 0.0, shake_px=rng.randint(3, 7))
    dist = 440.0
    while True:
        s = RendererSettings(distance_mm=dist, look_dy_mm=0.0, **kw)
        h = CameraPose(s.width, s.height, s.hfov_deg, s.distance_mm, s.tilt_deg, s.yaw_deg, s.roll_deg,
                       0.0, 0.0).homography((layout.size_mm / 2, layout.size_mm / 2))
        c = BoardPose(h).project(layout.outer_corners())
        if c.min() >= 4 and c[:, 0].max() <= s.width - 4 and c[:, 1].max() <= s.height - 4:
            return s
        dist += 10.0


def hand_cover(hands: tuple, layout: BoardLayout) -> np.ndarray:
    """Fraction of each cell's card square under the hands (board millimetres, 1 px/mm)."""
    n = int(layout.size_mm)
    mask = np.zeros((n, n), np.uint8)
    for hand in hands:
        for poly, _ in hand_polygons(hand):
            cv2.fillPoly(mask, [np.round(poly).astype(np.int32)], 1)
    out = np.zeros(N_CELLS)
    h = layout.card_mm / 2
    for i in range(N_CELLS):
        x, y = layout.cell_centre(i)
        out[i] = mask[int(y - h):int(y + h), int(x - h):int(x + h)].mean()
    return out


def still_trials(deck: Deck, db: KeypointDB, n: int, seed: int, hard: bool = False) -> dict[str, Any]:
    """Section 1: still boards from random poses, with and without a hand."""
    rng = random.Random(seed)
    vs = VisionSettings()
    layout = BoardLayout()
    per_cell = np.zeros((N_CELLS, 2))
    counts = {c: [0, 0] for c in (0, 1, 2)}
    ident = [0, 0]
    cells_ok = [0, 0]
    occl = [0, 0]
    hidden_wrong = 0
    hand_ident = [0, 0]
    cpu_full, wall_full, cpu_find = [], [], []
    no_board = misread = 0
    for k in range(n):
        faces = [deck.faces[i // 2] for i in range(N_CELLS)]
        rng.shuffle(faces)
        up_n = k % 3
        states = ["face_down"] * N_CELLS
        order = list(range(N_CELLS))
        rng.shuffle(order)
        up = [(k // 3) % N_CELLS] if up_n >= 1 else []
        if up_n == 2:
            up.append(next(c for c in order if c not in up))
        for c in up:
            states[c] = "face_up"
        for c in [c for c in order if c not in up][:rng.randint(0, 6)]:
            states[c] = "removed"
        r = BoardRenderer(deck, random_pose(rng, hard), seed=seed * 1000 + k)
        for with_hand in (False, True):
            hands: tuple = ()
            if with_hand:
                target = rng.choice(up) if up and rng.random() < 0.7 else rng.randrange(N_CELLS)
                hands = ((r.hand_over(target, rng.uniform(0, 0.9)),) if rng.random() < 0.6 else
                         (r.passing_hand(layout.cell_centre(target), rng.uniform(0.3, 0.7), rng.random() < 0.5),))
            img = r.frame(Scene(tuple(faces), tuple(states), hands))
            a = FrameAnalyser(db, vs.sift, vs.board)
            t0 = time.thread_time_ns()
            found = a.find_board(img)
            cpu_find.append((time.thread_time_ns() - t0) / 1e6)
            if not found:
                no_board += 1
                continue
            t0, w0 = time.thread_time_ns(), time.perf_counter_ns()
            res = a.explain(img)
            cpu_full.append((time.thread_time_ns() - t0) / 1e6)
            wall_full.append((time.perf_counter_ns() - w0) / 1e6)
            obs = [c.observation for c in res] if res else None
            if obs is None:
                no_board += 1
                continue
            if not with_hand:
                seen_up = 0
                for i, s in enumerate(states):
                    o = obs[i]
                    right = o.state == _EXPECT[s] and (s != "face_up" or o.face == faces[i])
                    if not right and o.state != "occluded":
                        misread += 1  # a definite wrong answer, not an "I cannot see it"
                    cells_ok[0] += right
                    cells_ok[1] += 1
                    if s == "face_up":
                        ident[0] += right
                        ident[1] += 1
                        per_cell[i] += (right, 1)
                    seen_up += o.state == "face_up"
                counts[up_n][0] += seen_up == up_n
                counts[up_n][1] += 1
            else:
                cover = hand_cover(hands, layout)
                for i, s in enumerate(states):
                    o = obs[i]
                    if o.state == "occluded":
                        if cover[i] >= 0.5:
                            occl[0] += 1
                        continue
                    wrong = o.state != _EXPECT[s] or (s == "face_up" and o.face != faces[i])
                    if cover[i] >= 0.5:
                        hidden_wrong += wrong
                    if s == "face_up":
                        hand_ident[0] += not wrong
                        hand_ident[1] += 1
                occl[1] += int((cover >= 0.5).sum())
    frames = sum(v[1] for v in counts.values())
    return {
        "trials": n,
        "frames_without_board": no_board,
        "identity_accuracy": ident[0] / max(1, ident[1]),
        "identity_instances": ident[1],
        "cell_accuracy": cells_ok[0] / max(1, cells_ok[1]),
        "cells_misread": misread,
        "count_accuracy": sum(v[0] for v in counts.values()) / max(1, frames),
        "count_accuracy_by_up": {str(c): v[0] / max(1, v[1]) for c, v in counts.items()},
        "count_trials_by_up": {str(c): v[1] for c, v in counts.items()},
        "identity_accuracy_per_cell": [round(a / max(1, b), 3) for a, b in per_cell],
        "identity_trials_per_cell": [int(b) for _, b in per_cell],
        "occluded_recall": occl[0] / max(1, occl[1]),
        "hidden_cells": occl[1],
        "hidden_wrong": hidden_wrong,
        "identity_precision_with_hand": hand_ident[0] / max(1, hand_ident[1]),
        "ms_full_frame_p50": statistics.median(cpu_full),
        "ms_full_frame_p95": percentile(cpu_full, 95),
        "ms_full_frame_wall_p50": statistics.median(wall_full),
        "ms_board_find_p50": statistics.median(cpu_find),
        "ms_board_find_p95": percentile(cpu_find, 95),
    }


def glare_trials(deck: Deck, db: KeypointDB, n: int, seed: int) -> dict[str, Any]:
    """Section 4: still boards under a lamp's glare (0.2-0.5), every cell analysed afresh."""
    rng = random.Random(seed)
    vs = VisionSettings()
    bare = [0, 0]
    cards_empty = no_board = 0
    per_glare: dict[str, list[int]] = {}
    for k in range(n):
        faces = [deck.faces[i // 2] for i in range(N_CELLS)]
        rng.shuffle(faces)
        order = list(range(N_CELLS))
        rng.shuffle(order)
        states = ["face_down"] * N_CELLS
        for c in order[:rng.randint(0, 2)]:
            states[c] = "face_up"
        for c in [c for c in order if states[c] == "face_down"][:rng.randint(2, 12)]:
            states[c] = "removed"
        glare = (0.2, 0.35, 0.5)[k % 3]
        pose = random_pose(rng).model_copy(update={"glare": glare})
        img = BoardRenderer(deck, pose, seed=seed * 1000 + k).frame(Scene(tuple(faces), tuple(states), ()))
        res = FrameAnalyser(db, vs.sift, vs.board).explain(img)
        if res is None:
            no_board += 1
            continue
        g = per_glare.setdefault(f"{glare:g}", [0, 0])
        for i, s in enumerate(states):
            empty = res[i].observation.state == "empty"
            if s == "removed":
                bare[0] += empty
                bare[1] += 1
                g[0] += empty
                g[1] += 1
            else:
                cards_empty += empty
    return {
        "trials": n,
        "frames_without_board": no_board,
        "bare_cells": bare[1],
        "empty_recall": bare[0] / max(1, bare[1]),
        "empty_recall_by_glare": {k: v[0] / max(1, v[1]) for k, v in sorted(per_glare.items())},
        "cards_read_empty": cards_empty,
    }


def _event_diff(got: list, expected: list) -> tuple[int, int]:
    sm = difflib.SequenceMatcher(a=expected, b=got, autojunk=False)
    false = missed = 0
    for op, i1, i2, j1, j2 in sm.get_opcodes():
        if op in ("replace", "delete"):
            missed += i2 - i1
        if op in ("replace", "insert"):
            false += j2 - j1
    return false, missed


def filmed_games(deck: Deck, db: KeypointDB, seeds: list[int], time_scale: float, max_fps: float,
                 frame_rate: float, glare: float = 0.0) -> dict[str, Any]:
    """Section 2 (and 3 with time scale 1, 4 with glare): whole games filmed and read."""
    vs = VisionSettings(frame_rate_hz=frame_rate, max_fps=max_fps, renderer=RendererSettings(glare=glare))
    cpu, render_ms, lags = [], [], []
    false_ev, missed_ev, exact, moves, passing_frames = [], [], 0, 0, 0
    matched_missed = 0
    stream = Counter()
    frames_n = catch_up = 0
    wall0 = time.perf_counter()
    for seed in seeds:
        g = film_game(deck, db, vs, seed=seed, time_scale=time_scale)
        got = [(e.event, frozenset(e.cells)) for e in g.events]
        f, m = _event_diff(got, g.expected)
        false_ev.append(f)
        missed_ev.append(m)
        exact += got == g.expected
        n_matched = sum(e == "pair_matched" for e, _ in g.expected)
        matched_missed += max(0, n_matched - sum(e == "pair_matched" for e, _ in got))
        moves += g.moves
        prev_hand = True
        for fr in g.frames:
            cpu.append(fr.cpu_us / 1000)
            render_ms.append(fr.render_us / 1000)
            lags.append(fr.lag_s)
            frames_n += 1
            catch_up += fr.catch_up
            hand = bool(fr.truth.hands)
            if not hand:
                for i, s in enumerate(fr.truth.states):
                    if s != "face_up":
                        continue
                    o = fr.observations[i]
                    if o.state == "face_up" and o.face == fr.truth.faces[i]:
                        stream["right"] += 1
                    elif o.state == "occluded":
                        stream["not_yet_after_hand" if prev_hand else "not_seen"] += 1
                    else:
                        stream["wrong"] += 1
            else:
                passing_frames += 1
            prev_hand = hand
    n_up = sum(stream.values())
    return {
        "games": len(seeds),
        "games_exact": exact,
        "moves": moves,
        "frames": frames_n,
        "frames_with_hands": passing_frames,
        "catch_up_frames": catch_up,
        "false_events_per_game": sum(false_ev) / len(seeds),
        "missed_events_per_game": sum(missed_ev) / len(seeds),
        "pair_matched_missed": matched_missed,
        "ms_per_frame_p50": statistics.median(cpu),
        "ms_per_frame_p95": percentile(cpu, 95),
        "ms_render_p50": statistics.median(render_ms),
        "lag_world_s_p95": percentile(lags, 95),
        "identity_accuracy_stream": stream["right"] / max(1, n_up),
        "stream_face_up_instances": n_up,
        "stream_wrong_identities": stream["wrong"],
        "stream_not_yet_after_hand": stream["not_yet_after_hand"],
        "stream_not_seen": stream["not_seen"],
        "wall_s": time.perf_counter() - wall0,
    }


def _grid(values: list[float]) -> list[str]:
    return [" ".join(f"{v:5.2f}" for v in values[r * 4:(r + 1) * 4]) for r in range(4)]


def report(fig: dict[str, Any]) -> None:
    """Print the readable tables."""
    print(f"vision benchmark, {fig['machine']['cpu_model']}, {fig['machine']['cpus_usable']} cpus, "
          f"load {fig['machine']['loadavg_1m_start']}, OpenCV {cv2.__version__}, 640x480, 1 thread\n")
    rows = [
        ("still: identity_accuracy", "still", "identity_accuracy", "{:.4f}"),
        ("still: cell_accuracy", "still", "cell_accuracy", "{:.4f}"),
        ("still: cells misread (not unknown)", "still", "cells_misread", "{}"),
        ("still: count_accuracy", "still", "count_accuracy", "{:.4f}"),
        ("still: count acc. 0 / 1 / 2 up", "still", "count_accuracy_by_up", None),
        ("still: occluded_recall", "still", "occluded_recall", "{:.3f}"),
        ("still: hidden cells read wrong", "still", "hidden_wrong", "{}"),
        ("still: identity with a hand", "still", "identity_precision_with_hand", "{:.4f}"),
        ("still: ms full frame p50 / p95", "still", None, None),
        ("still: ms finding the board p50 / p95", "still", None, None),
        ("glare+shake: identity_accuracy", "hard", "identity_accuracy", "{:.4f}"),
        ("glare+shake: cell_accuracy", "hard", "cell_accuracy", "{:.4f}"),
        ("glare+shake: cells misread (not unknown)", "hard", "cells_misread", "{}"),
        ("glare+shake: count acc. 0 / 1 / 2 up", "hard", "count_accuracy_by_up", None),
        ("glare+shake: hidden cells read wrong", "hard", "hidden_wrong", "{}"),
        ("glare+shake: frames, board not found", "hard", "frames_without_board", "{}"),
        ("games: exact / played", "games", None, None),
        ("games: false_events_per_game", "games", "false_events_per_game", "{:.2f}"),
        ("games: missed_events_per_game", "games", "missed_events_per_game", "{:.2f}"),
        ("games: ms_per_frame p50 / p95", "games", None, None),
        ("games: render ms p50", "games", "ms_render_p50", "{:.1f}"),
        ("games: identity_accuracy_stream", "games", "identity_accuracy_stream", "{:.4f}"),
        ("games: wrong identities in stream", "games", "stream_wrong_identities", "{}"),
        ("games: lag p95 (world s)", "games", "lag_world_s_p95", "{:.2f}"),
        ("live 1x: ms_per_frame p50 / p95", "live", None, None),
        ("glare 0.2-0.5: empty_recall", "glare", "empty_recall", "{:.4f}"),
        ("glare 0.2-0.5: cards read empty", "glare", "cards_read_empty", "{}"),
        ("glare 0.35 games: exact / played", "glare_games", None, None),
        ("glare 0.35 games: pair_matched missed", "glare_games", "pair_matched_missed", "{}"),
    ]
    print(f"{'figure':38s}" + "".join(f"{d:>24s}" for d in DECKS))
    for label, sec, key, fmt in rows:
        cells = []
        for d in DECKS:
            x = fig["decks"][d][sec]
            if label.endswith("0 / 1 / 2 up"):
                v = x["count_accuracy_by_up"]
                cells.append(f"{v['0']:.3f} / {v['1']:.3f} / {v['2']:.3f}")
            elif label.endswith("ms full frame p50 / p95"):
                cells.append(f"{x['ms_full_frame_p50']:.1f} / {x['ms_full_frame_p95']:.1f}")
            elif label.endswith("finding the board p50 / p95"):
                cells.append(f"{x['ms_board_find_p50']:.1f} / {x['ms_board_find_p95']:.1f}")
            elif "games: exact" in label:
                cells.append(f"{x['games_exact']} / {x['games']}")
            elif "ms_per_frame" in label:
                cells.append(f"{x['ms_per_frame_p50']:.2f} / {x['ms_per_frame_p95']:.1f}")
            else:
                cells.append(fmt.format(x[key]))
        print(f"{label:38s}" + "".join(f"{c:>24s}" for c in cells))
    for d in DECKS:
        for sec, what in (("still", ""), ("hard", ", glare + shake")):
            s = fig["decks"][d][sec]
            print(f"\nTable 5, identity accuracy per grid cell ({d} deck{what}; rows A-D, columns 1-4; "
                  f"{min(s['identity_trials_per_cell'])}-{max(s['identity_trials_per_cell'])} trials per cell):")
            for line in _grid(s["identity_accuracy_per_cell"]):
                print("   " + line)
    print("\nbars: " + ", ".join(f"{k} {'ok' if v else 'MISSED'}" for k, v in fig["bars_met"].items()))


def run(quick: bool) -> dict[str, Any]:
    """Every section on both decks."""
    cv2.setNumThreads(1)
    cache = VisionSettings().cache_dir
    trials = 48 if quick else 240
    seeds = [101, 102] if quick else [101, 102, 103, 104, 105]
    fig: dict[str, Any] = {"benchmark": "vision", "machine": machine_info(), "opencv": cv2.__version__,
                           "quick": quick, "decks": {}}
    for name in DECKS:
        deck = resolve_deck(name, cache)
        db = cached_db(deck, 75.0, cache)[0]
        games = filmed_games(deck, db, seeds, time_scale=8.0, max_fps=30.0, frame_rate=15.0)
        live = filmed_games(deck, db, seeds[:1], time_scale=1.0, max_fps=30.0, frame_rate=15.0)
        fig["decks"][name] = {"deck": deck.name, "still": still_trials(deck, db, trials, seed=7), "games": games,
                              "live": live, "hard": still_trials(deck, db, trials, seed=8, hard=True),
                              "glare": glare_trials(deck, db, trials // 2, seed=9),
                              "glare_games": filmed_games(deck, db, seeds[:1] if quick else seeds[:3], time_scale=8.0,
                                                          max_fps=30.0, frame_rate=15.0, glare=0.35)}
        print(f"  {name}: done", file=sys.stderr, flush=True)
    flat = {d: {**v["still"], **{k: v["games"][k] for k in ("false_events_per_game", "ms_per_frame_p50")}}
            for d, v in fig["decks"].items()}
    fig["bars_met"] = {
        f"{k} {d}": (flat[d][k] >= bar if "accuracy" in k else flat[d][k] <= bar)
        for k, bar in BARS.items() for d in DECKS
    }
    for d in DECKS:
        fig[f"identity_accuracy_{d}"] = flat[d]["identity_accuracy"]
        fig[f"count_accuracy_{d}"] = flat[d]["count_accuracy"]
        fig[f"false_events_per_game_{d}"] = flat[d]["false_events_per_game"]
        fig[f"ms_per_frame_p50_{d}"] = flat[d]["ms_per_frame_p50"]
        fig[f"ms_per_frame_p95_{d}"] = fig["decks"][d]["games"]["ms_per_frame_p95"]
    return fig


def main(argv: list[str] | None = None) -> int:
    """Run, print the tables, then the JSON line."""
    ap = argparse.ArgumentParser(prog="python -m benchmarks.vision", description=__doc__.split("\n\n")[0])
    ap.add_argument("--quick", action="store_true", help="fewer trials and games (a smoke run)")
    ap.add_argument("--out", type=Path, help="also write the JSON figures to this file")
    args = ap.parse_args(argv)
    fig = run(args.quick)
    report(fig)
    line = json.dumps(fig)
    if args.out:
        args.out.write_text(line + "\n")
    print(line, flush=True)
    return 0


if __name__ == "__main__":
    sys.exit(main())
