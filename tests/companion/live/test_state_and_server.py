"""The live view's state and web server, over real HTTP on loopback."""

from __future__ import annotations

import json
import threading
import time
import urllib.error
import urllib.request

import cv2
import numpy as np
import pytest

from companion.live import (
    LiveFeed,
    LiveSample,
    LiveServer,
    LiveState,
    PadView,
    ViewMessage,
    parse_view_address,
)
from companion.live.feed import overlay_jpeg
from companion.live.messages import BEGIN, END, FRAME, PHASE, SAMPLE
from companion.live.server import LiveViewError
from zynq.ps import MarkerDetector

PAD = PadView(0.0, 0.0, 0.3, 0.86, 1.9)


def sample(t_s: float, altitude_m: float = 5.0) -> LiveSample:
    return LiveSample(t_s, "align", 1.0, -0.5, altitude_m, altitude_m, 0.1, -0.2, 3.0,
                      0.2, -0.1, 0.0, 1.5, "OFFBOARD", True, "live", 0, 0, None, 2.5)


def get(url: str) -> tuple[int, dict[str, str], bytes]:
    try:
        with urllib.request.urlopen(url, timeout=5) as response:
            return response.status, dict(response.headers), response.read()
    except urllib.error.HTTPError as exc:
        return exc.code, dict(exc.headers), exc.read()


@pytest.fixture
def served() -> tuple[LiveState, str]:
    state = LiveState("test")
    with LiveServer(state, "127.0.0.1", 0) as server:
        yield state, server.url


def test_the_page_is_served_whole_with_no_external_asset(served):
    _, url = served
    status, headers, body = get(url)
    page = body.decode()
    assert status == 200 and headers["Content-Type"].startswith("text/html")
    assert "<canvas" in page and "/api/state" in page and "/frame.jpg" in page
    assert "http://" not in page and "https://" not in page  # works offline: nothing fetched


def test_the_state_hands_out_each_sample_once_by_number(served):
    state, url = served
    for t in (0.0, 0.1, 0.2):
        state.publish(ViewMessage("7", SAMPLE, sample(t)))
    first = json.loads(get(url + "api/state?since=0")[2])
    assert first["trial"] == "7" and [s["t_s"] for s in first["samples"]] == [0.0, 0.1, 0.2]
    state.publish(ViewMessage("7", SAMPLE, sample(0.3, altitude_m=4.0)))
    second = json.loads(get(url + f"api/state?since={first['seq']}")[2])
    assert [s["altitude_m"] for s in second["samples"]] == [4.0]


def test_a_poll_waits_for_the_next_sample_instead_of_spinning(served):
    state, url = served
    state.publish(ViewMessage("1", SAMPLE, sample(0.0)))
    first = json.loads(get(url + "api/state?since=0")[2])
    timer = threading.Timer(0.3, lambda: state.publish(ViewMessage("1", SAMPLE, sample(0.5))))
    timer.start()
    started = time.monotonic()
    answer = json.loads(get(url + f"api/state?since={first['seq']}&version={first['version']}")[2])
    assert [s["t_s"] for s in answer["samples"]] == [0.5]
    assert time.monotonic() - started >= 0.25  # it waited for the sample, not answered empty


def test_the_frame_is_the_newest_jpeg_with_its_number(served):
    state, url = served
    assert get(url + "frame.jpg")[0] == 404  # nothing yet: not a broken image
    for shade in (40, 200):
        _, jpeg = cv2.imencode(".jpg", np.full((36, 64), shade, np.uint8))
        state.publish(ViewMessage("1", FRAME, jpeg.tobytes()))
    status, headers, body = get(url + "frame.jpg")
    assert status == 200 and headers["Content-Type"] == "image/jpeg"
    assert headers["X-Frame-Seq"] == "2"
    decoded = cv2.imdecode(np.frombuffer(body, np.uint8), cv2.IMREAD_GRAYSCALE)
    assert abs(int(decoded.mean()) - 200) < 5


def test_an_unknown_path_is_404(served):
    assert get(served[1] + "nothing")[0] == 404


def test_the_view_follows_one_trial_until_it_ends():
    state = LiveState()
    state.publish(ViewMessage("3", BEGIN, PAD))
    state.publish(ViewMessage("3", SAMPLE, sample(1.0)))
    state.publish(ViewMessage("4", SAMPLE, sample(9.0)))  # another worker's trial: not now
    shown = state.snapshot(0)
    assert shown["trial"] == "3" and [s["t_s"] for s in shown["samples"]] == [1.0]
    assert shown["pad"]["yaw_rad"] == pytest.approx(0.3)
    state.publish(ViewMessage("3", END, "success"))
    assert state.snapshot(0)["phase"] == "ended: success"
    state.publish(ViewMessage("4", SAMPLE, sample(9.1)))
    after = state.snapshot(0)
    assert after["trial"] == "4" and after["generation"] == shown["generation"] + 1
    assert [s["t_s"] for s in after["samples"]] == [9.1]  # the page starts its plots afresh


def test_a_second_server_on_a_taken_port_is_a_one_line_error(served):
    port = int(served[1].rsplit(":", 1)[1].strip("/"))
    with pytest.raises(LiveViewError, match=f"cannot serve the live view on 127.0.0.1:{port}"):
        LiveServer(LiveState(), "127.0.0.1", port)


@pytest.mark.parametrize("text, expected", [("127.0.0.1:8765", ("127.0.0.1", 8765)),
                                             ("9000", ("127.0.0.1", 9000)),
                                             ("0.0.0.0:0", ("0.0.0.0", 0)),
                                             ("[::1]:8080", ("::1", 8080))])
def test_view_addresses(text, expected):
    assert parse_view_address(text) == expected


@pytest.mark.parametrize("text", ["localhost", "host:99999", ":80x", ""])
def test_bad_view_addresses_are_refused(text):
    with pytest.raises(ValueError, match="--view wants"):
        parse_view_address(text)


def test_the_feed_publishes_frames_with_the_overlay_and_the_latest_sample(pad_frame):
    image, altitude, sizes = pad_frame
    overlay_jpeg(MarkerDetector(), image, altitude, sizes)  # the detector compiles (numba) first
    state = LiveState()
    rate_hz = 2.0  # slow beside the 5 ms cycles, so that even a loaded machine's tell apart
    feed = LiveFeed(state, "9", PAD, rate_hz=rate_hz)
    cycles = 0
    start = time.monotonic()
    while (cycles < 60 or state.frames_published < 3) and time.monotonic() < start + 30:
        state.snapshot(0)  # a page asks: the feed makes frames for it
        feed.sample(sample(0.1 * cycles))
        feed.frame(image, altitude, sizes)
        time.sleep(0.005)
        cycles += 1
    elapsed_s = time.monotonic() - start
    feed.sample(sample(99.0))
    feed.close("success")
    shown = state.snapshot(0)
    assert shown["phase"] == "ended: success" and shown["samples"][-1]["t_s"] == 99.0
    assert state.frames_published >= 3
    # at the feed's rate, not every cycle's sample: one a period, one a frame, one at the close
    # (a bound in the elapsed time, so that a loaded machine's slow cycles cannot break it)
    at_most = elapsed_s * rate_hz + 1 + state.frames_published + 1
    assert len(shown["samples"]) <= at_most < cycles
    jpeg = cv2.imdecode(np.frombuffer(state.frame()[1], np.uint8), cv2.IMREAD_COLOR)
    assert jpeg.shape[1] == 640  # scaled for the page
    # the overlay's colours are there: the detector found the pad and drew its boxes
    blue, green, red = (jpeg[..., c].astype(int) for c in range(3))
    assert ((green > 150) & (red < 80) & (blue < 80)).sum() > 50  # the ring's green box


def test_the_end_of_a_trial_wakes_a_waiting_page_and_is_waited_for():
    state = LiveState()
    assert state.wait_until_seen(0.0) is False  # nobody watching: nothing to wait for
    state.publish(ViewMessage("1", SAMPLE, sample(0.0)))
    first = state.snapshot(0)
    threading.Timer(0.2, lambda: state.publish(ViewMessage("1", END, "success"))).start()
    answer = state.snapshot(first["seq"], first["version"], wait_s=5.0)
    assert answer["phase"] == "ended: success" and answer["samples"] == []
    assert state.wait_until_seen(0.0)  # that page has everything
    state.publish(ViewMessage("1", PHASE, "later"))
    assert not state.wait_until_seen(0.1)  # ... until something newer comes


def test_no_frame_is_made_while_no_page_is_watching(pad_frame):
    state = LiveState()
    feed = LiveFeed(state, "9", PAD, rate_hz=50.0)
    for i in range(20):
        feed.sample(sample(0.1 * i))
        feed.frame(*pad_frame)
        time.sleep(0.01)
    feed.close("success")
    assert state.frames_published == 0 and not state.watched()
    assert state.snapshot(0)["samples"]  # the numbers are kept for a page that comes later
    assert state.watched()  # ... and now one has come
