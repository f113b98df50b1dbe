"""The keypoint database of a deck: SIFT descriptors of every face at a few scales, in one file.

The file is a NumPy ``.npz`` archive (read with ``allow_pickle=False``, so it carries no code)
holding a JSON header, the descriptors, their card-normalised positions, their face labels
and the card back as a grey template. The header's ``format`` and ``version`` are checked on
load; a file of another version is refused with a message that says how to rebuild it.
"""

from __future__ import annotations

import json
import os
import tempfile
import zipfile
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any

import cv2
import numpy as np

from services.vision.decks import Deck

DB_FORMAT = "brian-vision-keypoints"
DB_VERSION = 1
# (size relative to the expected card side, extra blur sigma): a card is seen sharper or softer
# and a little larger or smaller than nominal, depending on where it lies and on the optics.
SCALES: tuple[tuple[float, float], ...] = ((1.0, 0.7), (0.8, 1.1), (1.4, 1.2))
BACK_PX = 64
_ARRAYS = ("header", "descriptors", "points", "labels", "back")


class DBError(ValueError):
    """A keypoint database file that cannot be used."""


def sift(contrast: float = 0.03, max_keypoints: int = 0) -> cv2.SIFT:
    """The SIFT extractor used for enrolment and detection (same contrast threshold on both sides).

    Args:
        contrast: SIFT's contrast threshold.
        max_keypoints: Keep only the strongest this many (0: all); descriptors dominate the
            cost of a region, so the detector caps them while enrolment keeps all.
    """
    return cv2.SIFT_create(nfeatures=max_keypoints, contrastThreshold=contrast)


@dataclass
class KeypointDB:
    """SIFT descriptors of a deck's faces.

    Attributes:
        faces: Face names; ``labels`` index into it.
        descriptors: float32 (N, 128).
        points: float32 (N, 2), each keypoint's position as a fraction of the card side.
        labels: int32 (N,), the face of each descriptor.
        back: uint8 grey template of the card back, ``BACK_PX`` square.
        meta: The header (deck name and digest, scales, card size, versions).
    """

    faces: list[str]
    descriptors: np.ndarray
    points: np.ndarray
    labels: np.ndarray
    back: np.ndarray
    meta: dict[str, Any] = field(default_factory=dict)

    def save(self, path: str | Path) -> Path:
        """Write the database (atomically) to ``path``; returns the path."""
        out = Path(path)
        out.parent.mkdir(parents=True, exist_ok=True)
        header = {"format": DB_FORMAT, "version": DB_VERSION, "faces": self.faces, **self.meta}
        fd, tmp = tempfile.mkstemp(prefix=f".{out.name}-", suffix=".npz", dir=out.parent)
        os.close(fd)
        np.savez_compressed(tmp, header=np.frombuffer(json.dumps(header).encode(), np.uint8),
                            descriptors=self.descriptors, points=self.points, labels=self.labels, back=self.back)
        os.replace(tmp, out)
        return out

    @classmethod
    def load(cls, path: str | Path) -> KeypointDB:
        """Read a database file.

        Raises:
            DBError: the file is missing, corrupt, not a keypoint database, or of another version.
        """
        p = Path(path)
        arrays = _read_arrays(p)
        header = _read_header(p, arrays["header"])
        d, pts, lab, back = (arrays[k] for k in ("descriptors", "points", "labels", "back"))
        faces = header.get("faces")
        problem = _arrays_problem(d, pts, lab, back, faces)
        if problem:
            raise DBError(f"{p}: the database arrays are inconsistent ({problem}; corrupt file?)")
        meta = {k: v for k, v in header.items() if k not in ("format", "version", "faces")}
        return cls(list(faces), d.astype(np.float32), pts.astype(np.float32), lab.astype(np.int32),
                   back.astype(np.uint8), meta)


def _read_arrays(p: Path) -> dict[str, np.ndarray]:
    try:
        with np.load(p, allow_pickle=False) as z:
            missing = [k for k in _ARRAYS if k not in z.files]
            if missing:
                raise DBError(f"{p} is not a Brian keypoint database (no {missing[0]!r} array)")
            return {k: z[k] for k in _ARRAYS}
    except FileNotFoundError:
        raise DBError(f"keypoint database {p} does not exist (build one with: brian vision enroll DECK)") from None
    except (OSError, ValueError, zipfile.BadZipFile, EOFError) as exc:
        raise DBError(f"{p} is not a readable keypoint database: {exc}") from None


def _read_header(p: Path, raw: np.ndarray) -> dict[str, Any]:
    try:
        header = json.loads(raw.tobytes().decode())
    except (UnicodeDecodeError, json.JSONDecodeError) as exc:
        raise DBError(f"{p}: the database header is corrupt: {exc}") from None
    if not isinstance(header, dict):
        raise DBError(f"{p}: the database header is a JSON {type(header).__name__}, not an object (corrupt file?)")
    if header.get("format") != DB_FORMAT:
        raise DBError(f"{p} is not a Brian keypoint database (format {header.get('format')!r})")
    if header.get("version") != DB_VERSION:
        raise DBError(f"{p} is keypoint database version {header.get('version')}; this Brian reads version "
                      f"{DB_VERSION}: rebuild it with brian vision enroll")
    return header


def _arrays_problem(d: np.ndarray, pts: np.ndarray, lab: np.ndarray, back: np.ndarray, faces: Any) -> str | None:
    """What is wrong with a database's arrays and face list, or None."""
    if not isinstance(faces, list) or not all(isinstance(f, str) for f in faces):
        return "the header's faces are not a list of names"
    if not all(np.issubdtype(a.dtype, np.number) for a in (d, pts, back)) or not np.issubdtype(lab.dtype, np.integer):
        return "an array is not numeric"
    if d.ndim != 2 or d.shape[1] != 128 or not len(d) or pts.shape != (len(d), 2) or lab.shape != (len(d),):
        return f"descriptors {d.shape}, points {pts.shape}, labels {lab.shape}"
    if lab.min() < 0 or lab.max() >= len(faces):
        return f"labels outside the {len(faces)} faces"
    if not (np.isfinite(d).all() and np.isfinite(pts).all()):
        return "descriptors or points are not finite"
    if back.ndim != 2 or not back.size:
        return f"the card back has shape {back.shape}, not a grey image"
    return _plain_back(back)


MIN_BACK_SPREAD = 4.0
"""Least grey-level spread (standard deviation) of a card back: cells are read face down by
matching its template, and a plain one matches anything (every cell read face down)."""


def _plain_back(back: np.ndarray) -> str | None:
    spread = float(back.std())
    if spread < MIN_BACK_SPREAD:
        return (f"the card back is plain (grey spread {spread:.1f}, at least {MIN_BACK_SPREAD:g} needed): a "
                "face-down card could not be told from anything else; use a back with a pattern")
    return None


def card_views(image: np.ndarray, card_px: float) -> list[tuple[np.ndarray, float]]:
    """The grey views of one card image that get enrolled: (view, its side in pixels)."""
    grey = cv2.cvtColor(image, cv2.COLOR_BGR2GRAY) if image.ndim == 3 else image
    views = []
    for rel, blur in SCALES:
        side = max(16, int(round(card_px * rel)))
        v = cv2.resize(grey, (side, side), interpolation=cv2.INTER_AREA)
        views.append((cv2.GaussianBlur(v, (0, 0), blur) if blur > 0 else v, float(side)))
    return views


def enrol(deck: Deck, card_px: float, contrast: float = 0.03) -> KeypointDB:
    """Build the keypoint database of ``deck`` for cards seen about ``card_px`` pixels wide.

    A face without any keypoint is enrolled empty (it can never be recognised); the enrolment
    report (:mod:`services.vision.enrol`) says so.

    Raises:
        DBError: no face of the deck yields a keypoint.
    """
    ext = sift(contrast)
    descs, pts, labels = [], [], []
    for k, name in enumerate(deck.faces):
        for view, side in card_views(deck.image(name), card_px):
            kps, d = ext.detectAndCompute(view, None)
            if d is None or not kps:
                continue
            descs.append(d)
            pts.append(np.array([kp.pt for kp in kps], np.float32) / side)
            labels.append(np.full(len(kps), k, np.int32))
    if not descs:
        raise DBError(f"no face of deck {deck.name} has a single SIFT keypoint")
    back = cv2.resize(cv2.cvtColor(deck.back, cv2.COLOR_BGR2GRAY), (BACK_PX, BACK_PX), interpolation=cv2.INTER_AREA)
    plain = _plain_back(back)
    if plain is not None:
        raise DBError(f"deck {deck.name}: {plain}")
    meta = {"deck": deck.name, "deck_digest": deck.digest, "card_px": card_px, "scales": [list(s) for s in SCALES],
            "sift_contrast": contrast, "opencv": cv2.__version__}
    return KeypointDB(list(deck.faces), np.vstack(descs), np.vstack(pts), np.concatenate(labels), back, meta)


def cached_db(deck: Deck, card_px: float, cache_dir: Path) -> tuple[KeypointDB, Path]:
    """The database of ``deck``, built once and kept under ``cache_dir`` (keyed by deck content)."""
    path = cache_dir / "db" / f"{deck.name}-{deck.digest}-{int(round(card_px * 10))}-v{DB_VERSION}.npz"
    if path.exists():
        try:
            return KeypointDB.load(path), path
        except DBError:
            pass  # a stale or broken cache entry is rebuilt
    db = enrol(deck, card_px)
    db.save(path)
    return db, path
