from __future__ import annotations

import numpy as np
import pytest

from sitl.camera import Camera, CameraParams
from sitl.marker import expected_sizes_px
from sitl.pose import Pose
from sitl.world import World, WorldParams


@pytest.fixture(scope="module")
def pad_frame() -> tuple[np.ndarray, float, tuple[int, int]]:
    """A rendered frame 4 m over the pad, its altitude and the sizes the PC would send."""
    camera = Camera(CameraParams(), World(WorldParams(), seed=np.random.default_rng(0)))
    return camera.render_gray(Pose(0.3, -0.2, -4.0, 0.0, 0.0, 0.4)), 4.0, expected_sizes_px(4.0)
