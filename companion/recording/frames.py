"""The frames the DUT received, as a lossless PNG sequence, and ``frames.csv``: per frame the
time, the pose it was rendered from, and the altitude and expected sizes the PC answers with.

PNG encoding (about 10 ms a 1280x720 frame here) runs on a thread of its own so that a real-time
loop does not wait for it; :meth:`close` waits for every frame queued."""

from __future__ import annotations

import csv
import queue
import threading
from pathlib import Path

import numpy as np

from sitl.pose import Pose

COLUMNS = ("frame", "t_s", "north_m", "east_m", "down_m", "roll_rad", "pitch_rad", "yaw_rad",
           "altitude_sent_m", "ring_px", "square_px", "image", "dut_time_s")
_PNG_COMPRESSION = 1  # fastest; the files are still about a third of raw
_QUEUE_FRAMES = 64    # the writer may lag this far before the loop waits for it


class FrameRecorder:
    def __init__(self, folder: Path, save_images: bool = True) -> None:
        self._images = folder / "frames"
        self._save_images = save_images
        if save_images:
            self._images.mkdir(parents=True, exist_ok=True)
        self._csv_file = open(folder / "frames.csv", "w", newline="")
        self._csv = csv.writer(self._csv_file)
        self._csv.writerow(COLUMNS)
        self._csv_file.flush()
        self._queue: queue.Queue[tuple[Path, np.ndarray] | None] = queue.Queue(_QUEUE_FRAMES)
        self._writer = threading.Thread(target=self._write_images, name="frame-recorder",
                                        daemon=True)
        self._writer.start()
        self.frames = 0

    def frame(self, frame_id: int, t_s: float, pose: Pose, altitude_m: float,
              sizes_px: tuple[int, int], image: np.ndarray | None, dut_time_s: float) -> None:
        """``dut_time_s`` and ``altitude_m`` are kept to the last bit (repr): a replay gives the
        DUT exactly what it was given."""
        name = ""
        if self._save_images and image is not None:
            name = f"frames/{frame_id:06d}.png"
            self._queue.put((self._images.parent / name, image))
        self._csv.writerow((frame_id, f"{t_s:.4f}", f"{pose.north_m:.4f}", f"{pose.east_m:.4f}",
                            f"{pose.down_m:.4f}", f"{pose.roll_rad:.5f}", f"{pose.pitch_rad:.5f}",
                            f"{pose.yaw_rad:.5f}", repr(float(altitude_m)), sizes_px[0],
                            sizes_px[1], name, repr(float(dut_time_s))))
        self._csv_file.flush()
        self.frames += 1

    def _write_images(self) -> None:
        import cv2

        while (item := self._queue.get()) is not None:
            path, image = item
            cv2.imwrite(str(path), image, [cv2.IMWRITE_PNG_COMPRESSION, _PNG_COMPRESSION])

    def close(self) -> None:
        self._queue.put(None)
        self._writer.join()
        self._csv_file.close()
