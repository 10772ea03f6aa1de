"""The single-pass run labeller finds exactly OpenCV's 8-connected components."""

import cv2
import numpy as np
from hypothesis import given, settings
from hypothesis import strategies as st
from hypothesis.extra.numpy import arrays

from zynq.pl.fast import label
from zynq.pl.labeller import RunLabeller
from zynq.pl.objects import AREA, COLUMNS, X_MAX, X_MIN, Y_MAX, Y_MIN


def brute_force_table(binary: np.ndarray) -> np.ndarray:
    """Object statistics from OpenCV's label image, computed independently with NumPy."""
    count, labels = cv2.connectedComponents(binary, connectivity=8)
    rows = []
    for lab in range(1, count):
        ys, xs = np.nonzero(labels == lab)
        rows.append((len(xs), xs.sum(), ys.sum(), xs.min(), ys.min(), xs.max(), ys.max()))
    return np.array(rows, dtype=np.int64).reshape(-1, len(COLUMNS))


def same_objects(a: np.ndarray, b: np.ndarray) -> bool:
    return sorted(map(tuple, a.tolist())) == sorted(map(tuple, b.tolist()))


@settings(max_examples=200, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 24), st.integers(1, 24)),
              elements=st.integers(0, 1)))
def test_labeller_matches_opencv_on_any_binary_image(binary) -> None:
    table = RunLabeller(binary).run()
    assert same_objects(table, brute_force_table(binary))
    assert np.array_equal(table, label(binary))


def test_u_shapes_and_diagonals_merge_into_one_object() -> None:
    binary = np.zeros((8, 12), np.uint8)
    binary[1:7, 1] = binary[1:7, 5] = binary[6, 1:6] = 1   # a U: two labels merge at the bottom
    binary[1, 7] = binary[2, 8] = binary[3, 9] = binary[4, 8] = binary[5, 7] = 1  # diagonal chain
    binary[1:4, 11] = 1
    table = RunLabeller(binary).run()
    assert len(table) == 3
    u = table[np.argmax(table[:, AREA])]
    assert (u[X_MIN], u[Y_MIN], u[X_MAX], u[Y_MAX]) == (1, 1, 5, 6)
    chain = [row for row in table if row[X_MIN] == 7][0]
    assert chain[AREA] == 5 and chain[Y_MAX] == 5


def test_provisional_labels_cover_exactly_the_object_pixels() -> None:
    rng = np.random.default_rng(3)
    binary = (rng.random((40, 60)) < 0.3).astype(np.uint8)
    labeller = RunLabeller(binary)
    labeller.run()
    assert np.array_equal(labeller.labels != 0, binary != 0)


def test_empty_and_full_images() -> None:
    assert RunLabeller(np.zeros((5, 7), np.uint8)).run().shape == (0, len(COLUMNS))
    full = RunLabeller(np.ones((5, 7), np.uint8)).run()
    assert full.tolist() == [[35, 5 * 21, 7 * 10, 0, 0, 6, 4]]
    assert np.array_equal(label(np.zeros((5, 7), np.uint8)), np.zeros((0, 7), np.int64))


def test_a_frame_of_isolated_pixels_gives_one_object_each() -> None:
    binary = np.zeros((720, 1280), np.uint8)
    binary[::2, ::2] = 1  # 230400 isolated pixels
    table = label(binary)
    assert len(table) == 360 * 640 and np.all(table[:, AREA] == 1)
    assert table[-1].tolist() == [1, 1278, 718, 1278, 718, 1278, 718]


@settings(max_examples=100, deadline=None)
@given(arrays(np.uint8, st.tuples(st.integers(1, 20), st.integers(1, 20)),
              elements=st.integers(0, 1)),
       st.integers(0, 3), st.integers(0, 3), st.integers(0, 3), st.integers(0, 3))
def test_a_box_around_the_objects_gives_the_same_table(binary, top, bottom, left, right) -> None:
    """The fast path passes the threshold region as the box: any box holding every object pixel
    (here the image embedded in a larger zero frame) must give the same objects."""
    framed = np.pad(binary, ((top, bottom), (left, right)))
    box = (left, top, binary.shape[1], binary.shape[0])
    shifted = brute_force_table(binary) + np.array([0, 0, 0, left, top, left, top])
    shifted[:, 1] += left * shifted[:, AREA]
    shifted[:, 2] += top * shifted[:, AREA]
    assert same_objects(label(framed, box), shifted)
    assert np.array_equal(label(framed, box), label(framed))


def test_runs_touching_only_at_a_corner_merge_but_not_across_an_empty_row() -> None:
    binary = np.zeros((6, 10), np.uint8)
    binary[0, 0:3] = 1
    binary[1, 3:5] = 1      # touches the run above diagonally only
    binary[3, 3:5] = 1      # row 2 is empty: a separate object
    binary[4, 6] = binary[5, 8] = 1  # two columns apart: separate
    table = label(binary)
    assert sorted(table[:, AREA].tolist()) == [1, 1, 2, 5]


def test_any_nonzero_value_is_an_object_pixel() -> None:
    binary = np.array([[1, 2, 0, 255], [0, 7, 0, 0]], np.uint8)
    assert np.array_equal(label(binary), label((binary != 0).astype(np.uint8)))
    assert label(binary)[:, AREA].tolist() == [3, 1]
