"""Vision service configuration: detector, frame source, deck, board and renderer settings."""

from __future__ import annotations

from pathlib import Path

from pydantic import Field, field_validator

from common.config import Section, ServiceConfig, xdg_home


def _default_cache() -> Path:
    return xdg_home("XDG_CACHE_HOME", ".cache") / "brian" / "vision"


class CameraSettings(Section):
    """A V4L2 webcam, opened through OpenCV.

    Attributes:
        device: Index (``0``) or device path (``/dev/video0``).
        width: Requested frame width.
        height: Requested frame height.
        fps: Requested frame rate (wall frames per second).
        fourcc: Requested pixel format; ``MJPG`` lets USB 2 cameras deliver 640x480 at 30 fps.
        reopen_s: Wall seconds between attempts to reopen a missing or lost camera.
    """

    device: int | str = 0
    width: int = Field(default=640, ge=64, le=4096)
    height: int = Field(default=480, ge=48, le=4096)
    fps: float = Field(default=30.0, gt=0.0, le=120.0)
    fourcc: str | None = "MJPG"
    reopen_s: float = Field(default=2.0, gt=0.0)


class FileSourceSettings(Section):
    """A video file or a folder of images, played as camera frames.

    Attributes:
        path: The video file or image folder.
        loop: Start again at the end (otherwise the source ends).
    """

    path: Path | None = None
    loop: bool = False


class RendererSettings(Section):
    """The simulated camera: draws the simulated world's board as a camera would see it.

    Attributes:
        width: Frame width.
        height: Frame height.
        hfov_deg: Horizontal field of view.
        distance_mm: Camera distance from the point it looks at.
        tilt_deg: Slant of the optical axis from straight down.
        yaw_deg: Side the camera looks from (0 = the robot's side, facing the player).
        roll_deg: Rotation about the optical axis.
        look_dx_mm: Point looked at, right of the board centre.
        look_dy_mm: Point looked at, towards the player from the board centre.
        jitter_mm: Standard deviation of a card's placement in its cell.
        jitter_deg: Standard deviation of a card's rotation.
        light_gradient: Relative change of brightness across the frame.
        vignette: Relative darkening at the frame corners.
        colour_cast: Largest relative gain difference between colour channels.
        brightness: Overall gain.
        blur_sigma: Gaussian blur of the optics (pixels).
        noise_sigma: Sensor noise standard deviation (grey levels).
        jpeg_quality: JPEG compression quality of every frame (0 = no compression).
        glare: Strength of a specular glare spot from a lamp (peak brightness added, 0..1; 0 = none).
        shake_prob: Fraction of frames blurred by camera shake or a fast pan.
        shake_px: Length of the shake's motion blur (pixels).
        hand_tone: Skin colour of the hands (BGR).
        passing_hands_per_min: Mean rate of hands that pass over the board without a move
            (reaching, pointing), per world minute.
        passing_hand_s: How long a passing hand stays over the board, world seconds.
        frames_per_scene: Under a time scale the camera films each still scene of the world at
            least this many times, at its world frame rate, before it shows live frames again
            (see ``docs/vision.md``).
        hand_frames: The same for a scene with a hand over the board.
        seed: Seed of the layout, lighting, hands and noise (added to ``common.seed``).
    """

    width: int = Field(default=640, ge=160, le=1920)
    height: int = Field(default=480, ge=120, le=1080)
    hfov_deg: float = Field(default=60.0, gt=10.0, lt=150.0)
    distance_mm: float = Field(default=450.0, gt=100.0)
    tilt_deg: float = Field(default=30.0, ge=0.0, le=60.0)
    yaw_deg: float = 0.0
    roll_deg: float = 0.0
    look_dx_mm: float = 0.0
    look_dy_mm: float = -30.0
    jitter_mm: float = Field(default=2.0, ge=0.0, le=8.0)
    jitter_deg: float = Field(default=3.0, ge=0.0, le=20.0)
    light_gradient: float = Field(default=0.35, ge=0.0, le=1.0)
    vignette: float = Field(default=0.25, ge=0.0, le=0.8)
    colour_cast: float = Field(default=0.06, ge=0.0, le=0.3)
    brightness: float = Field(default=1.0, gt=0.2, le=2.0)
    blur_sigma: float = Field(default=0.8, ge=0.0, le=4.0)
    noise_sigma: float = Field(default=4.0, ge=0.0, le=30.0)
    jpeg_quality: int = Field(default=75, ge=0, le=100)
    glare: float = Field(default=0.0, ge=0.0, le=1.0)
    shake_prob: float = Field(default=0.0, ge=0.0, le=1.0)
    shake_px: int = Field(default=5, ge=2, le=25)
    hand_tone: tuple[int, int, int] = (140, 170, 220)
    passing_hands_per_min: float = Field(default=3.0, ge=0.0, le=60.0)
    passing_hand_s: float = Field(default=1.2, gt=0.0, le=10.0)
    frames_per_scene: int = Field(default=5, ge=1, le=30)
    hand_frames: int = Field(default=2, ge=1, le=30)
    seed: int = 0


class BoardSettings(Section):
    """The play mat and how it is found in the frame.

    Attributes:
        card_mm: Side of a card.
        pitch_mm: Distance between cell centres.
        margin_mm: Mat border around the grid, holding the markers.
        marker_mm: Side of an ArUco marker.
        corners_px: A saved calibration: the image pixels of the mat's corners (TL, TR, BR, BL
            as the player sees the mat); when set, markers are not looked for.
        min_markers: Markers that must be seen to find the board.
        refresh_s: Seconds of a ``frame_rate_hz`` camera between checks that the board has not moved
            (counted as ``refresh_s x frame_rate_hz`` analysed frames; a bumped camera, a new frame
            size or a failed check bring the next check forward).
        px_per_mm: Scale of the rectified, top-down view the detector works on.
    """

    card_mm: float = Field(default=60.0, gt=0.0)
    pitch_mm: float = Field(default=72.0, gt=0.0)
    margin_mm: float = Field(default=40.0, gt=0.0)
    marker_mm: float = Field(default=30.0, gt=0.0)
    corners_px: list[list[float]] | None = None
    min_markers: int = Field(default=3, ge=1, le=4)
    refresh_s: float = Field(default=5.0, gt=0.0)
    px_per_mm: float = Field(default=1.25, gt=0.2, le=5.0)

    @field_validator("corners_px")
    @classmethod
    def _four_points(cls, v: list[list[float]] | None) -> list[list[float]] | None:
        if v is not None and (len(v) != 4 or any(len(p) != 2 for p in v)):
            raise ValueError("corners_px is four [x, y] points: top-left, top-right, bottom-right, bottom-left")
        return v


class SiftSettings(Section):
    """The card detector's thresholds (see ``docs/vision.md`` for how each was measured).

    Attributes:
        max_keypoints: Strongest SIFT keypoints kept per analysed region (descriptors are the
            expensive part).
        ratio: Class-aware Lowe ratio: best match against the best match of another card.
        min_matches: Matches of one card in one cluster to consider it.
        min_inliers: Matches consistent with one similarity transform to accept a card.
        cluster_eps: Single-linkage radius of a card region, in card sides.
        back_ncc: Normalised cross-correlation with the card back above which a cell is face down.
        empty_std: Grey-level spread of a cell's centre, once a smooth shading (glare, a lighting
            gradient) is taken away, below which it may be bare mat.
        empty_chroma: Distance between the hues of the cell centre and the mat border (unit
            vectors of their colours without the grey part, which a white glare changes; 0.15
            is about 8.6 degrees) below which a smooth cell is empty.
        empty_colour_ratio: The cell centre's colour may be this many times stronger or weaker
            than the mat border's (the light across the mat differs) and still be bare mat.
        skin_occluded: Fraction of skin-coloured pixels at which a cell is occluded outright,
            without SIFT (a hand over a cell covers nearly all of it; no face comes close).
        skin_moving: Fraction of skin-coloured pixels above which a moving cell is taken to have a
            hand in it (and is not analysed until it holds still).
        change_threshold: Mean grey-level change of a cell's thumbnail that marks it changed
            (since its last analysis) or moving (since the previous frame).
        hot_frames: Frames a changed cell is analysed afresh after the one it settled in.
        refresh_every: Re-analyse one unchanged cell every this many frames (slow drift).
        threads: OpenCV threads (1: the machine is shared with the other services).
    """

    max_keypoints: int = Field(default=100, ge=0)
    ratio: float = Field(default=0.8, gt=0.0, le=1.0)
    min_matches: int = Field(default=4, ge=2)
    min_inliers: int = Field(default=5, ge=3)
    cluster_eps: float = Field(default=0.55, gt=0.0)
    back_ncc: float = Field(default=0.55, ge=-1.0, le=1.0)
    empty_std: float = Field(default=8.0, gt=0.0)
    empty_chroma: float = Field(default=0.15, gt=0.0)
    empty_colour_ratio: float = Field(default=2.0, ge=1.0)
    skin_occluded: float = Field(default=0.7, ge=0.0, le=1.0)
    skin_moving: float = Field(default=0.03, ge=0.0, le=1.0)
    change_threshold: float = Field(default=6.0, gt=0.0)
    hot_frames: int = Field(default=3, ge=0, le=30)
    refresh_every: int = Field(default=8, ge=1)
    threads: int = Field(default=1, ge=0, le=16)


class VisionSettings(Section):
    """How vision watches the board.

    Attributes:
        detector: Board detector backend: ``oracle`` (the simulated world's board, no camera) or
            ``sift`` (frames from ``source`` through the SIFT pipeline).
        source: Frame source of the ``sift`` detector: ``renderer`` (the simulated camera),
            ``camera`` (a V4L2 webcam), ``video`` (a file) or ``images`` (a folder).
        frame_rate_hz: Frames analysed per world second.
        max_fps: Most frames analysed per wall second by the ``sift`` detector; under a time
            scale the world frame rate would ask for more than the machine can analyse.
        stable_frames: Consecutive frames a cell must show the same new state before it is
            believed (a hand passing over the board lasts fewer).
        min_confidence: Cell observations below this confidence are treated as occluded.
        group_frames: Frames a card event waits for the other card of a two-card move
            (flip back, removal) that is still changing, so one move is one event.
        board_period_s: The board snapshot is published when it changes and at least this often.
        deck: Deck of the ``sift`` detector and the renderer: ``default``, ``heldout`` or a folder.
        db: Keypoint database file; None builds (and caches) one from ``deck``.
        cache_dir: Where generated decks and databases are kept.
        camera: The ``camera`` source.
        video: The ``video`` source.
        images: The ``images`` source.
        renderer: The ``renderer`` source.
        board: The play mat.
        sift: The detector's thresholds.
    """

    detector: str = "oracle"
    source: str = "renderer"
    frame_rate_hz: float = Field(default=10.0, gt=0.0, le=60.0)
    max_fps: float = Field(default=30.0, gt=0.0, le=240.0)
    board_period_s: float = Field(default=1.0, gt=0.0)
    stable_frames: int = Field(default=3, ge=1, le=30)
    min_confidence: float = Field(default=0.5, ge=0.0, le=1.0)
    group_frames: int = Field(default=6, ge=0, le=30)
    deck: str = "default"
    db: Path | None = None
    cache_dir: Path = Field(default_factory=_default_cache)
    camera: CameraSettings = Field(default_factory=CameraSettings)
    video: FileSourceSettings = Field(default_factory=FileSourceSettings)
    images: FileSourceSettings = Field(default_factory=FileSourceSettings)
    renderer: RendererSettings = Field(default_factory=RendererSettings)
    board: BoardSettings = Field(default_factory=BoardSettings)
    sift: SiftSettings = Field(default_factory=SiftSettings)


class VisionConfig(ServiceConfig):
    """Config of the vision service."""

    vision: VisionSettings = Field(default_factory=VisionSettings)
