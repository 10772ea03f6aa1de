"""The vehicle's true velocity over the ground, from the downward camera's frames.

The client adds the autopilot's velocity-estimate error to every setpoint (companion/fc/bias.py).
It finds that error against the motion the autopilot's own position estimate shows, and on real
PX4 v1.16 SIH hovering at H_L that estimate wanders 0.12-0.23 m rms per axis, 0.04-0.065 m/s
over half a second (five recorded landings, docs/real_autopilots.md): after the correction the
vehicle still moved 0.07-0.13 m/s rms on its own, more than the land window allows. The camera
sees the real motion. Each frame is re-projected, small, onto a level camera facing north
(by the autopilot's attitude: its error is steady over the 0.2 s compared, so it cancels), and
phase correlation against a frame at least 0.2 s before gives the ground's shift: metres by the
rangefinder's height, less the camera's own swing about the centre of mass (it is mounted 0.5 m
ahead of it, so turning moves it). About 1 ms a frame; within 0.02 m/s of the truth in steady
flight below 3 m (tests/companion/test_ground_flow.py), 0.04-0.05 m/s rms a measurement at H_L
in landings (20 on real PX4 SIH, against its ground truth; docs/real_autopilots.md).
"""

from __future__ import annotations

from collections import deque

import cv2
import numpy as np

from companion.fc.bias import GroundVelocity
from companion.gimbal import level_camera_rotation
from sitl.camera import CameraParams
from sitl.pose import rotation_from_euler

SMALL_WIDTH_PX = 320   # frames are shrunk to this width first (cheap, and enough texture)
CANVAS_PX = 192        # the level, north-up square compared (about +/-31 degrees of view)
INTERVAL_S = 0.2       # frames this far apart are compared: shifts of pixels, not fractions
# A measurement every other frame (12.5 a second at 25 Hz), each against a frame at least
# INTERVAL_S before it: one every INTERVAL_S left the correction a quarter of a second behind
# PX4's error on average (real PX4 SIH at H_L, 20 landings: 0.054 m/s rms across from that
# alone; docs/real_autopilots.md, "How often the camera measures").
STRIDE_S = 0.08
JITTER_S = 0.01       # frame times this close to a period apart count as a period apart
MIN_HEIGHT_M = 0.3     # below, the view is too close; above, a pixel is too many centimetres
MAX_HEIGHT_M = 10.0
MIN_RESPONSE = 0.1     # phase correlation's peak: below this, no shift was found
MAX_CLIMB_M_S = 2.0    # two heights further apart than this allows: one is a rangefinder outlier
# (the world's sensor noise has them; the zoom taken out would be wrong: 2.4 m read at 1.0 m
# gave 1.2 m/s that was not there)


class GroundFlow:
    """Feed :meth:`update` every frame the camera takes; it answers every ``STRIDE_S`` (each
    answer over the last ``INTERVAL_S``, so consecutive answers share frames)."""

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
        # frames kept to compare against: (t, small, R, h), oldest first
        self._keys: deque[tuple[float, np.ndarray, np.ndarray, float]] = deque()

    def due(self, t_s: float) -> bool:
        """Whether a frame taken at ``t_s`` would be compared (else :meth:`update` skips it)."""
        keys = self._keys
        return not keys or not 0.0 < t_s - keys[-1][0] < STRIDE_S - JITTER_S

    def update(self, t_s: float, frame: np.ndarray, roll_rad: float, pitch_rad: float,
               yaw_rad: float, height_m: float) -> GroundVelocity | None:
        """A frame taken at ``t_s`` by the camera ``height_m`` above the ground, with the body's
        attitude then. Returns the velocity since the newest kept frame at least INTERVAL_S
        older, if there is one."""
        if not MIN_HEIGHT_M < height_m < MAX_HEIGHT_M:
            self._keys.clear()
            return None
        if not self.due(t_s):
            return None  # not even shrunk
        small = cv2.resize(frame, self._small_size, interpolation=cv2.INTER_AREA)
        rotation = rotation_from_euler(roll_rad, pitch_rad, yaw_rad)
        key = self._key_for(t_s)
        self._keys.append((t_s, small, rotation, height_m))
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

    def _key_for(self, t_s: float) -> tuple[float, np.ndarray, np.ndarray, float] | None:
        """The newest kept frame at least INTERVAL_S before ``t_s`` (older ones dropped)."""
        keys = self._keys

        def old_enough(key: tuple[float, np.ndarray, np.ndarray, float]) -> bool:
            return not 0.0 < t_s - key[0] < INTERVAL_S - JITTER_S

        while len(keys) >= 2 and old_enough(keys[1]):
            keys.popleft()
        if keys and old_enough(keys[0]):
            return keys.popleft() if len(keys) == 1 else keys[0]
        return None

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
