"""The body-fixed downward camera: pinhole projection, ground truth of the pad, rendering.

Frames. World NED, body FRD (``sitl.pose``). The camera sits at ``mount_*`` in the body frame and
looks along the body's down axis; image top = forward (body x), image right = body y. Its optical
frame (x right, y down, z along the optical axis) is therefore ``R_BC`` with columns body
(0,1,0), (-1,0,0), (0,0,1).

Pixels. OpenCV convention: pixel (col, row) has its centre at integer coordinates, so the image
centre is ``((width-1)/2, (height-1)/2)`` = (639.5, 359.5) for 1280x720, and the principal point
is there. ``x_px``/``y_px`` are measured from it (x right, y down).

A pinhole camera looking at the flat ground is a homography, so a frame is one perspective warp
of a pre-baked top-down ground map (see ``sitl.world``); rays at or above the horizon see sky.
"""

from __future__ import annotations

import math
from dataclasses import dataclass
from typing import TYPE_CHECKING

import cv2
import numpy as np

from sitl.pose import Pose, wrap_angle
from zynq.measurement import PadMeasurement

if TYPE_CHECKING:
    from sitl.world import World

#: Camera optical axes expressed in the body frame (columns: image right, image down, optical).
R_BODY_FROM_CAMERA = np.array([[0.0, -1.0, 0.0], [1.0, 0.0, 0.0], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, slots=True)
class CameraParams:
    """Pinhole intrinsics and the mount on the body (AirSim's default camera, the paper's mount)."""

    width_px: int = 1280
    height_px: int = 720
    hfov_deg: float = 90.0
    mount_forward_m: float = 0.5
    mount_right_m: float = 0.0
    mount_down_m: float = 0.1

    def __post_init__(self) -> None:
        if not (isinstance(self.width_px, int) and isinstance(self.height_px, int)
                and self.width_px > 1 and self.height_px > 1):
            raise ValueError(f"camera size must be whole pixels > 1, got "
                             f"{self.width_px}x{self.height_px}")
        if not (0.0 < self.hfov_deg < 180.0):
            raise ValueError(f"hfov_deg must be in (0, 180), got {self.hfov_deg}")
        for name in ("mount_forward_m", "mount_right_m", "mount_down_m"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"CameraParams.{name} must be finite")

    @property
    def focal_px(self) -> float:
        """Focal length in pixels (square pixels): 640 for 1280 px at 90 degrees."""
        return (self.width_px / 2.0) / math.tan(math.radians(self.hfov_deg) / 2.0)

    @property
    def center_px(self) -> tuple[float, float]:
        """The image centre (principal point) in pixel coordinates, (col, row)."""
        return ((self.width_px - 1) / 2.0, (self.height_px - 1) / 2.0)

    @property
    def mount_body_m(self) -> np.ndarray:
        return np.array([self.mount_forward_m, self.mount_right_m, self.mount_down_m])

    def intrinsics(self) -> np.ndarray:
        """K, the 3x3 camera matrix."""
        cx, cy = self.center_px
        f = self.focal_px
        return np.array([[f, 0.0, cx], [0.0, f, cy], [0.0, 0.0, 1.0]])


@dataclass(frozen=True, slots=True)
class PadInImage:
    """Where the pad's centre falls in the image and its heading there (DESIGN.md conventions).

    ``x_px``/``y_px``: projected pad centre minus the image centre (x right, y down);
    ``theta_rad``: direction from the rectangle's projected centroid to the square's, clockwise
    from image up, in (-pi, pi]; ``fully_in_view``: the whole ring is inside the frame.
    """

    x_px: float
    y_px: float
    theta_rad: float
    fully_in_view: bool

    def to_measurement(self) -> PadMeasurement:
        return PadMeasurement(self.x_px, self.y_px, self.theta_rad)


@dataclass(frozen=True, slots=True)
class CameraPose:
    """The camera's extrinsics for one body pose: R_CW (world -> camera) and its position."""

    rotation_cam_from_world: np.ndarray
    position_world_m: np.ndarray

    @classmethod
    def of(cls, params: CameraParams, pose: Pose) -> "CameraPose":
        values = (pose.north_m, pose.east_m, pose.down_m, pose.roll_rad, pose.pitch_rad,
                  pose.yaw_rad)
        if not all(math.isfinite(v) for v in values):
            raise ValueError(f"the camera needs a finite pose, got {pose}")
        r_wb = pose.rotation_world_from_body()
        position = pose.position_ned + r_wb @ params.mount_body_m
        return cls((r_wb @ R_BODY_FROM_CAMERA).T, position)


def project_points(params: CameraParams, cam: CameraPose,
                   points_world_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Pixel coordinates (N x 2, col/row) and depths (N,) of world points (N x 3, NED)."""
    pts = np.asarray(points_world_m, float)
    if pts.ndim != 2 or pts.shape[1] != 3:
        raise ValueError(f"points must be N x 3, got shape {pts.shape}")
    p_cam = (pts - cam.position_world_m) @ cam.rotation_cam_from_world.T
    depth = p_cam[:, 2]
    with np.errstate(divide="ignore", invalid="ignore"):
        uv = (p_cam @ params.intrinsics().T)[:, :2] / depth[:, None]
    return uv, depth


def image_from_ground(params: CameraParams, cam: CameraPose) -> np.ndarray:
    """Homography mapping ground points (north, east, 1) at z = 0 to pixels (col, row, 1)."""
    r = cam.rotation_cam_from_world
    t = -r @ cam.position_world_m
    return params.intrinsics() @ np.column_stack([r[:, 0], r[:, 1], t])


def ground_ray_coefficients(params: CameraParams, cam: CameraPose) -> np.ndarray:
    """(a, b, c): the world-down component of pixel (u, v)'s ray is a*u + b*v + c.

    Positive where the ray meets the ground ahead of the camera; the horizon is where it is 0.
    """
    r_wc = cam.rotation_cam_from_world.T
    return r_wc[2, :] @ np.linalg.inv(params.intrinsics())


class Camera:
    """Renders what the body-fixed downward camera sees in ``world`` from a vehicle pose."""

    def __init__(self, params: CameraParams, world: "World") -> None:
        self.params = params
        self.world = world

    def render(self, pose: Pose) -> np.ndarray:
        """The BGR uint8 frame (height x width x 3) seen from ``pose``."""
        return self.world.render(self.params, CameraPose.of(self.params, pose), gray=False)

    def render_gray(self, pose: Pose) -> np.ndarray:
        """The grey uint8 frame (height x width); about three times cheaper than :meth:`render`."""
        return self.world.render(self.params, CameraPose.of(self.params, pose), gray=True)

    def ground_truth(self, pose: Pose) -> PadInImage | None:
        """The pad's true place and heading in the image, or None if its centre is not in view."""
        cam = CameraPose.of(self.params, pose)
        pad = self.world.pad_points_world_m()
        uv, depth = project_points(self.params, cam, np.array(
            [pad["centre"], pad["square"], pad["rectangle"]]))
        if np.any(depth <= 0):
            return None
        w, h = self.params.width_px, self.params.height_px
        if not (_in_frame(uv[:1], w, h).all()):
            return None
        dx, dy = uv[1] - uv[2]
        ring_uv, ring_depth = project_points(self.params, cam, pad["ring"])
        fully = bool(np.all(ring_depth > 0) and _in_frame(ring_uv, w, h).all())
        cx, cy = self.params.center_px
        return PadInImage(float(uv[0, 0] - cx), float(uv[0, 1] - cy),
                          wrap_angle(math.atan2(dx, -dy)), fully)


def _in_frame(uv: np.ndarray, width: int, height: int) -> np.ndarray:
    """Whether pixel coordinates fall on the frame (pixel edges at -0.5 and size - 0.5)."""
    return ((uv[:, 0] >= -0.5) & (uv[:, 0] <= width - 0.5)
            & (uv[:, 1] >= -0.5) & (uv[:, 1] <= height - 0.5))


def warp_ground_map(ground_map: np.ndarray, image_from_map: np.ndarray, size: tuple[int, int],
                    border_value: tuple[int, ...]) -> np.ndarray:
    """One perspective warp of a top-down map into the image (bilinear, constant border)."""
    return cv2.warpPerspective(ground_map, np.linalg.inv(image_from_map), size,
                               flags=cv2.INTER_LINEAR | cv2.WARP_INVERSE_MAP,
                               borderMode=cv2.BORDER_CONSTANT, borderValue=border_value)
