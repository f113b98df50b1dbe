"""``brian vision ...``: offline tools of the vision service.

* ``enroll DECK``: build a deck's keypoint database; report faces too alike or too poor.
* ``detect --db DB IMAGE...``: the board state of each image, as one JSON object per line.
* ``calibrate IMAGE``: find the mat's markers and print the ``board.corners_px`` to save.
* ``mat OUT.png``: the play mat to print (real size at the given resolution).
* ``render OUT_DIR``: rendered sample frames of a dealt board, with their truth.
* ``grab OUT.png``: one frame from a webcam (to check the camera's view, then ``detect`` it).
"""

from __future__ import annotations

import json
import random
from pathlib import Path
from typing import Annotated, Optional

import cv2
import typer
from rich.console import Console
from rich.table import Table

from common.game import N_CELLS, cell_name
from services.vision.config import VisionSettings

app = typer.Typer(add_completion=False, no_args_is_help=True, help="Offline tools of the vision service.")
out = Console()
err = Console(stderr=True, soft_wrap=True)
# Print resolutions of the mat: below 50 dpi the markers are too coarse to find, and 600 dpi
# already takes 2 GB to draw (the 977 GiB that 100000 dpi asked for raised MemoryError).
MIN_DPI, MAX_DPI = 50, 600


def _fail(message: str, code: int = 2) -> typer.Exit:
    err.print(f"[red]error:[/red] {message}")
    return typer.Exit(code)


def _settings() -> VisionSettings:
    return VisionSettings()


@app.command()
def enroll(
    deck: Annotated[str, typer.Argument(help="Deck folder (8 face images + back), or a built-in: default, heldout")],
    out_path: Annotated[Optional[Path], typer.Option("--out", "-o", help="Database file (default: DECK/keypoints.npz)")] = None,
    strict: Annotated[bool, typer.Option(help="Exit 1 (and write nothing) if any face has a problem")] = False,
) -> None:
    """Build the keypoint database of a deck and report faces that are hard to recognise."""
    from services.vision.analyser import layout_of
    from services.vision.board import TopDown
    from services.vision.decks import DeckError, deck_folder, load_deck
    from services.vision.enrol import enrol_deck
    from services.vision.keypoints import DBError

    vs = _settings()
    try:
        folder = deck_folder(deck, vs.cache_dir)
        d = load_deck(folder)
        card_px = TopDown(layout_of(vs.board), vs.board.px_per_mm).card_px
        db, reports = enrol_deck(d, card_px)
    except (DeckError, DBError) as exc:
        raise _fail(str(exc)) from None
    table = Table(title=f"deck {d.name} ({folder}), cards seen {card_px:.0f} px wide")
    for col in ("face", "keypoints", "self matches", "views recognised", "closest rival", "verdict"):
        table.add_column(col)
    for r in reports:
        table.add_row(r.face, str(r.keypoints), f"{r.inliers:.1f}", f"{r.recognised}/4",
                      f"{r.rival} {r.rival_share:.0%}" if r.rival else "-",
                      "[red]problem[/red]" if r.problems else "[green]ok[/green]")
    out.print(table)
    bad = [r for r in reports if r.problems]
    for r in bad:
        out.print(f"[red]{r.face}[/red]: " + "; ".join(r.problems))
    if strict and bad:
        raise _fail(f"{len(bad)} faces have problems; no database written", 1)
    target = out_path or folder / "keypoints.npz"
    db.save(target)
    out.print(f"{len(db.descriptors)} descriptors of {len(db.faces)} faces written to {target}"
              + (f"; [yellow]{len(bad)} faces with problems[/yellow]" if bad else ""))


def _analyser(db_path: Path, corners: str | None):
    from services.vision.analyser import FrameAnalyser
    from services.vision.config import BoardSettings
    from services.vision.keypoints import DBError, KeypointDB

    vs = _settings()
    try:
        db = KeypointDB.load(db_path)
    except DBError as exc:
        raise _fail(str(exc)) from None
    board = vs.board
    if corners:
        try:
            pts = json.loads(corners)
            board = BoardSettings(**{**vs.board.model_dump(), "corners_px": pts})
        except (json.JSONDecodeError, ValueError) as exc:
            raise _fail(f"--corners is a JSON list of four [x, y] points: {exc}") from None
    cv2.setNumThreads(vs.sift.threads)
    return FrameAnalyser(db, vs.sift, board)


@app.command()
def detect(
    images: Annotated[list[Path], typer.Argument(help="Images of the board")],
    db: Annotated[Path, typer.Option("--db", help="Keypoint database (brian vision enroll)")],
    corners: Annotated[Optional[str], typer.Option(help="Mat corners in the image as JSON [[x,y]x4], "
                                                        "instead of finding the markers")] = None,
    explain: Annotated[bool, typer.Option(help="Add what decided each cell and the cheap test values")] = False,
) -> None:
    """Print, per image, the board state as one JSON object: each cell face-down / face-up / empty / occluded."""
    analyser = _analyser(db, corners)
    failed = 0
    for path in images:
        img = cv2.imread(str(path), cv2.IMREAD_COLOR) if path.is_file() else None
        if img is None:
            failed += 1
            print(json.dumps({"image": str(path), "error": f"cannot read image {path} (missing, not an image, "
                                                            "or corrupt)"}))
            continue
        analyser.reset()
        cells = analyser.explain(img)
        if cells is None:
            failed += 1
            print(json.dumps({"image": str(path), "error": analyser.board_problem}))
            continue
        rows = []
        for i, c in enumerate(cells):
            o = c.observation
            row = {"cell": cell_name(i), "state": o.state, "face": o.face, "confidence": round(o.confidence, 3)}
            if explain:
                row["decided_by"] = c.decided_by
                if c.tests is not None:
                    row["tests"] = {k: round(v, 3) for k, v in vars(c.tests).items()}
                if c.hit is not None:
                    row["inliers"] = c.hit.inliers
            rows.append(row)
        pose = analyser.pose
        print(json.dumps({"image": str(path), "board": {"markers": pose.markers if pose else 0},
                          "face_up": sum(r["state"] == "face_up" for r in rows), "cells": rows}))
    if failed:
        raise typer.Exit(1)


@app.command()
def calibrate(image: Annotated[Path, typer.Argument(help="An image of the mat with its markers in view")]) -> None:
    """Find the mat in an image and print its corners, to save as ``vision.board.corners_px``."""
    from services.vision.analyser import layout_of
    from services.vision.board import BoardNotFound, MarkerFinder

    vs = _settings()
    img = cv2.imread(str(image), cv2.IMREAD_GRAYSCALE) if image.is_file() else None
    if img is None:
        raise _fail(f"cannot read image {image} (missing, not an image, or corrupt)")
    layout = layout_of(vs.board)
    try:
        pose = MarkerFinder(layout, vs.board.min_markers).find(img)
    except BoardNotFound as exc:
        raise _fail(str(exc)) from None
    corners = [[round(float(x), 1), round(float(y), 1)] for x, y in pose.project(layout.outer_corners())]
    out.print(f"# {pose.markers} markers, {pose.rms_px:.2f} px rms; in deploy/<profile>.yaml under vision:")
    print(f"board:\n  corners_px: {json.dumps(corners)}")


@app.command()
def mat(
    path: Annotated[Path, typer.Argument(help="Output image (PNG)")],
    dpi: Annotated[int, typer.Option(min=MIN_DPI, max=MAX_DPI, help="Print resolution")] = 150,
) -> None:
    """Write the play mat (felt, cell outlines, the four markers) at real size for printing."""
    from services.vision.analyser import layout_of
    from services.vision.render.scene import draw_mat

    layout = layout_of(_settings().board)
    img = draw_mat(layout, dpi / 25.4, seed=0)
    if not cv2.imwrite(str(path), img):
        raise _fail(f"cannot write {path}")
    out.print(f"{path}: {layout.size_mm:.0f} mm square at {dpi} dpi ({img.shape[1]} px); cards {layout.card_mm:.0f} mm")


@app.command()
def render(
    out_dir: Annotated[Path, typer.Argument(help="Folder for the frames and truth.json")],
    deck: Annotated[str, typer.Option(help="Deck: default, heldout or a folder")] = "default",
    frames: Annotated[int, typer.Option(min=1, help="How many frames")] = 8,
    seed: Annotated[int, typer.Option(min=0, help="Seed of the deal, the states, the camera and the hands")] = 0,
) -> None:
    """Render frames of a random board state per frame (some with a hand), with the truth of each."""
    from services.vision.decks import DeckError, resolve_deck
    from services.vision.render.scene import BoardRenderer, Scene

    vs = _settings()
    try:
        d = resolve_deck(deck, vs.cache_dir)
    except DeckError as exc:
        raise _fail(str(exc)) from None
    rng = random.Random(seed)
    r = BoardRenderer(d, vs.renderer, seed=seed)
    faces = [d.faces[i // 2] for i in range(N_CELLS)]
    rng.shuffle(faces)
    out_dir.mkdir(parents=True, exist_ok=True)
    truth = []
    for k in range(frames):
        states = [rng.choice(("face_down", "face_down", "face_up", "removed")) for _ in range(N_CELLS)]
        hands = (r.hand_over(rng.randrange(N_CELLS), rng.random()),) if k % 2 else ()
        img = r.frame(Scene(tuple(faces), tuple(states), hands))
        name = f"frame{k:03d}.png"
        cv2.imwrite(str(out_dir / name), img)
        truth.append({"image": name, "faces": faces, "states": states, "hand": bool(hands)})
    (out_dir / "truth.json").write_text(json.dumps(truth, indent=1))
    out.print(f"{frames} frames and truth.json written to {out_dir}")



@app.command()
def grab(
    path: Annotated[Path, typer.Argument(help="Output image")],
    device: Annotated[str, typer.Option(help="Camera index or device path")] = "0",
    width: Annotated[int, typer.Option(min=1, help="Frame width")] = 640,
    height: Annotated[int, typer.Option(min=1, help="Frame height")] = 480,
    skip: Annotated[int, typer.Option(min=0, help="Frames to drop first (auto exposure settles)")] = 10,
) -> None:
    """Save one frame from a V4L2 webcam, as the ``camera`` source opens it."""
    from services.vision.sources.camera import open_camera

    try:
        cap = open_camera(device, width, height, 30.0, "MJPG")
    except FileNotFoundError as exc:
        raise _fail(str(exc)) from None
    if not cap.isOpened():
        raise _fail(f"could not open camera {device!r} with V4L2 (no such device, busy, or no permission)")
    img = None
    for _ in range(skip + 1):
        ok, frame = cap.read()
        if ok:
            img = frame
    cap.release()
    if img is None:
        raise _fail(f"camera {device!r} opened but delivered no frame")
    cv2.imwrite(str(path), img)
    out.print(f"{path}: {img.shape[1]}x{img.shape[0]} from camera {device}")
