"""The hardware-abstraction interface: what an observation is and what a robot can be asked.

One small contract (in the spirit of lerobot's ``Robot``) that the grasp loop talks to;
``sim.backend`` implements it over the PyBullet world and ``real.client`` over the
ZeroMQ bridge. Conventions: metres and radians; RGB uint8 (H, W, 3); depth float32
metres with 0 = invalid; the camera frame is OpenCV's; ``T_base_cam`` maps camera
coordinates into the arm's base frame.
"""
from __future__ import annotations

import abc
from dataclasses import dataclass, field

import numpy as np

from graspall.config import require

# How far below the seen surface point a pick may put the TCP (m): enough for the pads to straddle
# the cloth, not so far that the fingers drive into the furniture under it. Every robot's grasp
# depth (the sim's arm config, the real driver's) is held to it by ``validate_grasp_depth``.
GRASP_DEPTH_RANGE_M = (0.0, 0.05)


def validate_grasp_depth(depth_m: float, key: str) -> None:
    """Raise ``ConfigError`` naming ``key`` when ``depth_m`` lies outside ``GRASP_DEPTH_RANGE_M``."""
    lo, hi = GRASP_DEPTH_RANGE_M
    require(lo <= depth_m <= hi, key,
            f"must be in [{lo:g}, {hi:g}] m (the TCP just below the seen cloth, not into the furniture), got {depth_m}")


class RobotError(RuntimeError):
    """A robot command could not be carried out; the message says what to do next."""


class StoppedError(RobotError):
    """The robot was stopped (a stop request or a watchdog); call ``home()`` to resume."""


class UnknownBasketError(RobotError, KeyError):
    """``place`` named a basket the robot does not have."""


class ObservationError(ValueError):
    """An observation's arrays do not follow the interface's conventions."""


@dataclass(frozen=True)
class Observation:
    rgb: np.ndarray  # (H, W, 3) uint8
    depth: np.ndarray  # (H, W) float32 metres, 0 = invalid
    intrinsics: np.ndarray  # (3, 3) pinhole K of the colour camera (depth is registered to it)
    T_base_cam: np.ndarray  # (4, 4) camera -> arm base
    timestamp: float  # seconds (time.time() on the machine that captured it)

    def __post_init__(self) -> None:
        if self.rgb.ndim != 3 or self.rgb.shape[2] != 3 or self.rgb.dtype != np.uint8:
            raise ObservationError(f"rgb must be (H, W, 3) uint8, got {self.rgb.dtype} {self.rgb.shape}")
        if self.depth.shape != self.rgb.shape[:2] or self.depth.dtype != np.float32:
            raise ObservationError(f"depth must be float32 {self.rgb.shape[:2]} metres, got {self.depth.dtype} "
                                   f"{self.depth.shape}")
        if self.intrinsics.shape != (3, 3) or self.T_base_cam.shape != (4, 4):
            raise ObservationError("intrinsics must be (3, 3) and T_base_cam (4, 4)")


@dataclass
class PickResult:
    """What a pick achieved: ``holding`` is True only when cloth is really between the fingers."""
    holding: bool
    reason: str = ""  # why not, when not holding ("unreachable: ...", "nothing between the fingers")
    joint_path: list[list[float]] = field(default_factory=list, repr=False)  # (rad) what the arm did


@dataclass
class PlaceResult:
    released: bool
    basket: str
    reason: str = ""


def carriage_for(point_cell: np.ndarray, travel: tuple[float, float]) -> tuple[float, np.ndarray]:
    """Where a rail's carriage stops for ``point_cell`` and the point relative to the arm's base there.

    A cell with a rail (docs/cell.md) speaks the cell frame: the arm's base frame with the
    carriage at 0, the rail along y. The carriage stops level with the point, within its
    ``travel`` (m); past the rail's ends the arm reaches sideways. ``(0, 0)`` is a fixed base.
    """
    s = float(np.clip(point_cell[1], travel[0], travel[1]))
    return s, np.asarray(point_cell, dtype=np.float64) - np.array([0.0, s, 0.0])


class Robot(abc.ABC):
    """An arm with a gripper, an overhead RGB-D camera and named baskets."""

    @property
    @abc.abstractmethod
    def baskets(self) -> list[str]:
        """Names of the baskets ``place`` accepts (one per garment category)."""

    @property
    def workspace(self) -> tuple[np.ndarray, np.ndarray] | None:
        """Base-frame (min, max) corners of the box garments are picked from, or None for anywhere.

        The loop ignores segmented pixels outside it (baskets, floor), as a real cell's
        region of interest does.
        """
        return None

    @abc.abstractmethod
    def observe(self) -> Observation:
        """One synchronised RGB-D frame with the camera's calibration."""

    @abc.abstractmethod
    def pick(self, point_base: np.ndarray, approach_height_m: float) -> PickResult:
        """Approach ``point_base`` (3,) from above by ``approach_height_m``, descend, close, lift."""

    @abc.abstractmethod
    def place(self, basket: str) -> PlaceResult:
        """Carry what is held over ``basket`` and release it."""

    @abc.abstractmethod
    def set_down(self) -> None:
        """Lower what is held back onto the spot the last pick took it from, open, and rise clear of it
        (the loop's answer to a pick that brought up two garments); holding nothing, only open."""

    @abc.abstractmethod
    def home(self) -> None:
        """Move to the rest pose clear of the camera's view."""

    @abc.abstractmethod
    def stop(self) -> None:
        """Stop all motion now."""
