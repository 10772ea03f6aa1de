"""MAVLink 2 signing on a real loopback UDP link: with a key, the companion signs what it sends
and hears only an autopilot that signs with the same key."""

from __future__ import annotations

import hashlib
import socket
import time
from pathlib import Path

import pytest
from pymavlink.dialects.v20 import common as mavlink

from companion.clock import WallClock
from companion.fc import NotConnectedError, open_flight_controller
from companion.fc.pymavlink_backend.client import setup_signing
from companion.rig import RigConfig, open_rig
from companion.signing import load_signing_key

KEY = hashlib.sha256(b"hil-landing test passphrase").digest()
OTHER_KEY = hashlib.sha256(b"someone else").digest()


class SigningPeer:
    """An 'autopilot' on a UDP socket that sends HEARTBEATs, signed with ``key`` or unsigned."""

    def __init__(self, port: int, key: bytes | None) -> None:
        self.sock = socket.socket(socket.AF_INET, socket.SOCK_DGRAM)
        self.sock.connect(("127.0.0.1", port))
        self.sock.setblocking(False)
        self.mav = mavlink.MAVLink(self, 1, 1)
        if key is not None:
            setup_signing(self.mav, key)
        self.reader = mavlink.MAVLink(None, 0, 0)
        self.reader.robust_parsing = True

    def write(self, data: bytes) -> None:
        self.sock.send(data)

    def heartbeat(self) -> None:
        self.mav.heartbeat_send(mavlink.MAV_TYPE_QUADROTOR, mavlink.MAV_AUTOPILOT_PX4, 0,
                                (4 << 16) | (3 << 24), mavlink.MAV_STATE_STANDBY)

    def received(self) -> list:
        messages = []
        while True:
            try:
                data = self.sock.recv(65535)
            except BlockingIOError:
                return messages
            parser = mavlink.MAVLink(None, 0, 0)
            parser.robust_parsing = True
            messages += parser.parse_buffer(data) or []


def _signed_flag(message) -> bool:
    """The MAVLink 2 header's incompat flag that says a signature follows."""
    return bool(message.get_msgbuf()[2] & mavlink.MAVLINK_IFLAG_SIGNED)


def _exchange(fc, peer: SigningPeer, seconds: float = 0.6) -> None:
    end = time.monotonic() + seconds
    while time.monotonic() < end:
        peer.heartbeat()
        fc.poll()
        time.sleep(0.02)


@pytest.fixture
def signed_client():
    fc = open_flight_controller("udpin://127.0.0.1:0", WallClock(), signing_key=KEY,
                                heartbeat_interval_s=0.1)
    yield fc
    fc.close()


@pytest.mark.parametrize("peer_key", [None, OTHER_KEY], ids=["unsigned", "wrong-key"])
def test_an_autopilot_without_the_key_is_not_heard(signed_client, peer_key) -> None:
    peer = SigningPeer(signed_client.local_port, peer_key)
    _exchange(signed_client, peer)
    with pytest.raises(NotConnectedError):
        signed_client.autopilot


def test_the_key_holder_is_heard_and_everything_sent_is_signed(signed_client) -> None:
    peer = SigningPeer(signed_client.local_port, KEY)
    _exchange(signed_client, peer)
    assert signed_client.autopilot == "px4"
    sent = [m for m in peer.received() if m.get_type() != "BAD_DATA"]
    assert sent, "the client sent nothing"
    assert all(_signed_flag(m) for m in sent)
    verifier = mavlink.MAVLink(None, 0, 0)
    setup_signing(verifier, KEY)
    for message in sent:  # and the signatures verify with the key
        assert verifier.decode(bytearray(message.get_msgbuf())).get_type() == message.get_type()


def test_an_unsigned_client_cannot_read_a_signed_one_as_signed() -> None:
    """Without a key nothing is signed: the flag the test above checks can fail."""
    fc = open_flight_controller("udpin://127.0.0.1:0", WallClock(), heartbeat_interval_s=0.1)
    try:
        peer = SigningPeer(fc.local_port, None)
        _exchange(fc, peer)
        sent = [m for m in peer.received() if m.get_type() != "BAD_DATA"]
        assert sent and not any(_signed_flag(m) for m in sent)
    finally:
        fc.close()


def test_keys_from_hex_and_files(tmp_path: Path) -> None:
    assert load_signing_key(KEY.hex()) == KEY
    assert load_signing_key(f"  {KEY.hex().upper()}\n") == KEY
    text = tmp_path / "key.hex"
    text.write_text(KEY.hex() + "\n")
    raw = tmp_path / "key.bin"
    raw.write_bytes(KEY)
    assert load_signing_key(str(text)) == KEY
    assert load_signing_key(str(raw)) == KEY
    short = tmp_path / "short"
    short.write_bytes(b"abc")
    with pytest.raises(ValueError, match="neither 64 hex digits nor 32 raw bytes"):
        load_signing_key(str(short))
    with pytest.raises(ValueError, match="64 hex digits or a file"):
        load_signing_key("abc123")


def test_signing_with_the_mavsdk_backend_is_refused() -> None:
    config = RigConfig(fc_backend="mavsdk", signing_key=KEY.hex())
    with pytest.raises(ValueError, match="needs --fc-backend pymavlink"):
        with open_rig(config):
            pass
