"""The vehicle's true velocity over the ground, from the downward camera's frames.

The client adds the autopilot's velocity-estimate error to every setpoint (companion/fc/bias.py).
It finds that error against the motion the autopilot's own position estimate shows, and on real
PX4 v1.16 SIH hovering at H_L that estimate wanders 0.12-0.23 m rms per axis, 0.04-0.065 m/s
over half a second (five recorded landings, docs/real_autopilots.md): after the correction the
vehicle still moved 0.07-0.13 m/s rms on its own, more than the land window allows. The camera
sees the real motion. Each frame is re-projected, small, onto a level camera facing north
(by the autopilot's attitude: its error is steady over the 0.2 s compared, so it cancels), and
phase correlation against the frame of 0.2 s before gives the ground's shift: metres by the
rangefinder's height, less the camera's own swing about the centre of mass (it is mounted 0.5 m
ahead of it, so turning moves it). About 1 ms a frame; within 0.01 m/s of the truth below 3 m.
"""

from __future__ import annotations

import cv2
import numpy as np

from companion.fc.bias import GroundVelocity
from companion.gimbal import level_camera_rotation
from sitl.camera import CameraParams
from sitl.pose import rotation_from_euler

SMALL_WIDTH_PX = 320   # frames are shrunk to this width first (cheap, and enough texture)
CANVAS_PX = 192        # the level, north-up square compared (about +/-31 degrees of view)
INTERVAL_S = 0.2       # frames this far apart are compared: shifts of pixels, not fractions
MIN_HEIGHT_M = 0.3     # below, the view is too close; above, a pixel is too many centimetres
MAX_HEIGHT_M = 10.0
MIN_RESPONSE = 0.1     # phase correlation's peak: below this, no shift was found
MAX_CLIMB_M_S = 2.0    # two heights further apart than this allows: one is a rangefinder outlier
# (the world's sensor noise has them; the zoom taken out would be wrong: 2.4 m read at 1.0 m
# gave 1.2 m/s that was not there)


class GroundFlow:
    """Feed :meth:`update` every frame the camera takes; it answers every ``INTERVAL_S``."""

    def __init__(self, camera: CameraParams) -> None:
        scale = SMALL_WIDTH_PX / camera.width_px
        self._small_size = (SMALL_WIDTH_PX, round(camera.height_px * scale))
        k = camera.intrinsics()
        k[:2] *= scale
        self._focal_px = float(k[0, 0])
        self._k_inv = np.linalg.inv(k)
        centre = (CANVAS_PX - 1) / 2.0
        self._k_canvas = np.array([[self._focal_px, 0.0, centre], [0.0, self._focal_px, centre],
                                   [0.0, 0.0, 1.0]])
        self._mount_m = camera.mount_body_m
        self._window = cv2.createHanningWindow((CANVAS_PX, CANVAS_PX), cv2.CV_32F)
        self._key: tuple[float, np.ndarray, np.ndarray, float] | None = None  # t, small, R, h

    def due(self, t_s: float) -> bool:
        """Whether a frame taken at ``t_s`` would be compared (else :meth:`update` skips it)."""
        key = self._key
        return key is None or not 0.0 < t_s - key[0] < INTERVAL_S

    def update(self, t_s: float, frame: np.ndarray, roll_rad: float, pitch_rad: float,
               yaw_rad: float, height_m: float) -> GroundVelocity | None:
        """A frame taken at ``t_s`` by the camera ``height_m`` above the ground, with the body's
        attitude then. Returns the velocity since the key frame once that is old enough."""
        if not MIN_HEIGHT_M < height_m < MAX_HEIGHT_M:
            self._key = None
            return None
        key = self._key
        if not self.due(t_s):
            return None  # not even shrunk
        small = cv2.resize(frame, self._small_size, interpolation=cv2.INTER_AREA)
        rotation = rotation_from_euler(roll_rad, pitch_rad, yaw_rad)
        self._key = (t_s, small, rotation, height_m)
        if key is None or not 0.0 < t_s - key[0] < 5 * INTERVAL_S:
            return None
        if abs(height_m - key[3]) > MAX_CLIMB_M_S * (t_s - key[0]):
            return None
        # the ground drawn at the key frame's scale in both, so a descent's zoom is no shift
        before = self._canvas(key[1], key[2], 1.0)
        now = self._canvas(small, rotation, height_m / key[3])
        (dx_px, dy_px), response = cv2.phaseCorrelate(before, now, self._window)
        if response < MIN_RESPONSE:
            return None
        dt, metres_per_px = t_s - key[0], key[3] / self._focal_px
        # image down is south on the canvas: the ground moving down means the camera went north
        swing = (rotation - key[2]) @ self._mount_m
        centre_of_mass_up_m = (height_m + key[3]) / 2.0 + self._mount_m[2] * rotation[2, 2]
        return GroundVelocity(key[0], t_s, (dy_px * metres_per_px - swing[0]) / dt,
                              (-dx_px * metres_per_px - swing[1]) / dt,
                              centre_of_mass_up_m, min(1.0, response))

    def _canvas(self, small: np.ndarray, rotation_world_from_body: np.ndarray,
                zoom: float) -> np.ndarray:
        """``small`` seen by a level camera facing north, its focal length times ``zoom``."""
        level = level_camera_rotation(rotation_world_from_body)  # facing north
        k_canvas = self._k_canvas.copy()
        k_canvas[:2, :2] *= zoom
        homography = k_canvas @ level @ self._k_inv
        return cv2.warpPerspective(small, homography, (CANVAS_PX, CANVAS_PX),
                                   flags=cv2.INTER_LINEAR,
                                   borderMode=cv2.BORDER_REPLICATE).astype(np.float32)
