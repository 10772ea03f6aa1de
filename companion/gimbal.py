"""An electronic gimbal: the frame the DUT receives, turned as if the camera hung level.

The camera is fixed to the body, so a vehicle that leans (into a wind, or to brake) sees the
ground shifted by about ``h * tan(tilt)``: 0.28 m at 0.9 m for the 17 degrees the built-in
vehicle leans into the `wind` profile's 3 m/s (docs/faults.md). The DUT knows only the height
and centres that shifted view, not the vehicle. The companion knows the autopilot's attitude,
so it re-projects the frame through a pure rotation of the camera (the homography
``K R K^-1``), as PX4's and ArduPilot's precision landing rotate their target sensor's angles.

It turns the frame only by the tilt the estimate can vouch for: the part beyond
``deadband_deg``. PX4 SIH's roll and pitch estimates are off by about 1 degree for seconds
(docs/faults.md); de-rotating a vehicle that hovers nearly level by them would add that error
(1.5 cm at 0.9 m) to every landing. Below the dead band a frame goes through untouched, at no
cost.
"""

from __future__ import annotations

import math

import cv2
import numpy as np

from sitl.camera import R_BODY_FROM_CAMERA, CameraParams
from sitl.pose import rotation_from_euler

DEADBAND_DEG = 2.0


def level_camera_rotation(rotation_world_from_body: np.ndarray) -> np.ndarray:
    """Rays of the body-fixed camera -> rays of a camera hung level facing north (a rotation
    with yaw 0: a level camera with the body's own heading)."""
    return R_BODY_FROM_CAMERA.T @ rotation_world_from_body @ R_BODY_FROM_CAMERA


class ElectronicGimbal:
    def __init__(self, camera: CameraParams, deadband_deg: float = DEADBAND_DEG) -> None:
        if not (math.isfinite(deadband_deg) and deadband_deg >= 0.0):
            raise ValueError(f"deadband_deg must be >= 0, got {deadband_deg}")
        self.deadband_rad = math.radians(deadband_deg)
        self._size = (camera.width_px, camera.height_px)
        k = camera.intrinsics()
        self._k, self._k_inv = k, np.linalg.inv(k)

    def correction(self, roll_rad: float, pitch_rad: float) -> tuple[float, float]:
        """The (roll, pitch) the frame is turned back by: the tilt shortened by the dead band."""
        tilt = math.hypot(roll_rad, pitch_rad)
        if not math.isfinite(tilt) or tilt <= self.deadband_rad:
            return 0.0, 0.0
        keep = 1.0 - self.deadband_rad / tilt
        return roll_rad * keep, pitch_rad * keep

    def homography(self, roll_rad: float, pitch_rad: float) -> np.ndarray:
        """Pixels of the tilted camera -> pixels of a camera hung level (same heading)."""
        return self._k @ level_camera_rotation(rotation_from_euler(roll_rad, pitch_rad, 0.0)) \
            @ self._k_inv

    def level(self, image: np.ndarray, roll_rad: float, pitch_rad: float) -> np.ndarray:
        """``image`` as a level camera would have seen it (itself within the dead band)."""
        roll, pitch = self.correction(roll_rad, pitch_rad)
        if roll == 0.0 and pitch == 0.0:
            return image
        # the border repeats the edge: a black one would give the detector edges to find
        return cv2.warpPerspective(image, self.homography(roll, pitch), self._size,
                                   flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_REPLICATE)
