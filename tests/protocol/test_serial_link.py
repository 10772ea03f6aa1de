"""Serial links on real pseudo-terminals, loop:// and socket:// (127.0.0.1), through pyserial."""

import os
import select
import socket
import subprocess
import sys
import textwrap
import threading

import pytest
import serial

from protocol.decoding import DutLineDecoder, PcFrameDecoder
from protocol.encoding import encode, encode_altitude, encode_figures
from protocol.errors import HilLandingError
from protocol.messages import (
    AltitudeCentimetres,
    AltitudeMetres,
    NeedAltitude,
    RingSize,
    SquareSize,
    Trigger,
    TriggerAck,
    VelocitySetpoint,
)
from protocol.serial_link import LinkError, PtyPair, SerialLink, open_serial


def read_until(link: SerialLink, decoder, count: int, timeout_s: float = 5.0) -> list:
    """Decode from ``link`` until ``count`` messages arrived or nothing came for ``timeout_s``."""
    found: list = []
    while len(found) < count:
        chunk = link.read(timeout_s)
        if not chunk:
            break
        found += decoder.feed(chunk)
    return found


def test_both_directions_across_a_pty_pair() -> None:
    with PtyPair() as pair, SerialLink.open(pair.pc_path) as pc, \
            SerialLink.open(pair.dut_path) as dut:
        pc.write(encode_altitude(9.87) + encode_figures(128, 26) + encode(Trigger(True)))
        assert read_until(dut, PcFrameDecoder(), 5) == [
            AltitudeMetres(9), AltitudeCentimetres(87), RingSize(128), SquareSize(26),
            Trigger(True),
        ]
        dut.write(encode(TriggerAck(True)) + encode(VelocitySetpoint(3.456, 7.892, 1.936)))
        assert read_until(pc, DutLineDecoder(), 2) == [
            TriggerAck(True), VelocitySetpoint(3.456, 7.892, 1.936),
        ]


def test_every_byte_value_passes_unchanged() -> None:
    # Raw mode: no echo, no CR/LF translation, no XON/XOFF, ^C or ^D handling.
    payload = bytes(range(256)) * 4
    with PtyPair() as pair, SerialLink.open(pair.pc_path) as pc, \
            SerialLink.open(pair.dut_path) as dut:
        for sender, receiver in ((pc, dut), (dut, pc)):
            sender.write(payload)
            received = b""
            while len(received) < len(payload) and (chunk := receiver.read(5.0)):
                received += chunk
            assert received == payload
            assert sender.read(0.05) == b""  # nothing echoed back


def test_bulk_transfer_with_back_pressure() -> None:
    payload = os.urandom(300_000)  # more than the relay's and the ptys' buffers together
    with PtyPair() as pair, SerialLink.open(pair.pc_path) as pc, \
            SerialLink.open(pair.dut_path) as dut:
        writer = threading.Thread(target=pc.write, args=(payload,))
        writer.start()
        received = bytearray()
        while len(received) < len(payload) and (chunk := dut.read(5.0)):
            received += chunk
        writer.join(timeout=10)
        assert bytes(received) == payload


DUT_SCRIPT = textwrap.dedent(
    """
    import sys
    from protocol.decoding import PcFrameDecoder
    from protocol.encoding import encode
    from protocol.messages import NeedAltitude, Trigger, TriggerAck
    from protocol.serial_link import SerialLink

    # A tiny DUT in its own process: asks for altitude, then acknowledges triggers until T000.
    decoder = PcFrameDecoder()
    with SerialLink.open(sys.argv[1]) as link:
        link.write(encode(NeedAltitude()))
        while True:
            chunk = link.read(10.0)
            if not chunk:
                sys.exit(1)
            for message in decoder.feed(chunk):
                if isinstance(message, Trigger):
                    link.write(encode(TriggerAck(message.on)))
                    if not message.on:
                        sys.exit(0)
    """
)


def send_until(link: SerialLink, frame: bytes, wanted, attempts: int = 50) -> list:
    """Send ``frame`` every 0.2 s until ``wanted`` is read, as the reference client does."""
    decoder, found = DutLineDecoder(), []
    for _ in range(attempts):
        link.write(frame)
        found += decoder.feed(link.read(0.2))
        if wanted in found:
            break
    return found


def test_the_other_end_in_another_process() -> None:
    with PtyPair() as pair:
        dut = subprocess.Popen([sys.executable, "-c", DUT_SCRIPT, pair.dut_path])
        try:
            with SerialLink.open(pair.pc_path) as pc:
                # Bytes sent before the DUT opens its end are flushed by that open (like a
                # board that boots late), hence the retries.
                replies = send_until(pc, b"noise" + encode(Trigger(True)), TriggerAck(True))
                assert replies[-1] == TriggerAck(True)
                assert set(replies) <= {NeedAltitude(), TriggerAck(True)}
                assert send_until(pc, encode(Trigger(False)), TriggerAck(False))[-1] == TriggerAck(
                    False
                )
            assert dut.wait(timeout=10) == 0
        finally:
            dut.kill()
            dut.wait()


def test_an_end_can_be_closed_and_reopened() -> None:
    with PtyPair() as pair:
        with SerialLink.open(pair.dut_path) as dut:
            with SerialLink.open(pair.pc_path) as pc:
                pc.write(b"T111")
            assert dut.read(5.0) == b"T111"
            with SerialLink.open(pair.pc_path) as pc:
                dut.write(b"t:1\n")
                assert pc.read(5.0) == b"t:1\n"


def test_close_stops_the_relay_and_closes_every_descriptor() -> None:
    # Counting this process's descriptors, not checking /dev/pts/N: others may reuse the number.
    before = len(os.listdir("/proc/self/fd"))
    pair = PtyPair()
    assert len(os.listdir("/proc/self/fd")) == before + 6  # 2 masters, 2 slaves, a wake-up pipe
    with SerialLink.open(pair.pc_path), SerialLink.open(pair.dut_path):
        pass
    pair.close()
    pair.close()  # idempotent
    assert not pair._thread.is_alive()
    assert len(os.listdir("/proc/self/fd")) == before


def test_busy_port_is_a_one_line_link_error() -> None:
    with PtyPair() as pair, SerialLink.open(pair.pc_path):
        with pytest.raises(LinkError) as error:
            open_serial(pair.pc_path)
    assert str(error.value) == (
        f"cannot open serial port {pair.pc_path}: port is busy (open in another program)"
    )
    assert error.value.url == pair.pc_path


def test_missing_port_is_a_one_line_link_error(tmp_path) -> None:
    missing = str(tmp_path / "ttyUSB9")
    with pytest.raises(LinkError) as error:
        open_serial(missing)
    assert str(error.value) == f"cannot open serial port {missing}: No such file or directory"
    assert isinstance(error.value, OSError) and isinstance(error.value, HilLandingError)


def test_not_a_terminal_and_unknown_scheme() -> None:
    with pytest.raises(LinkError, match="^cannot open serial port /dev/null: .*[^\n]$"):
        open_serial("/dev/null")
    with pytest.raises(ValueError, match="protocol 'bogus' not known"):
        open_serial("bogus://x")


def test_reference_settings_are_the_defaults() -> None:
    port = open_serial("loop://")
    try:
        assert (port.baudrate, port.bytesize, port.parity, port.stopbits) == (
            57600, serial.EIGHTBITS, serial.PARITY_NONE, serial.STOPBITS_ONE,
        )
    finally:
        port.close()
    assert open_serial("loop://", baudrate=115200, timeout=None).baudrate == 115200


def test_loop_url_and_split_reads() -> None:
    with SerialLink.open("loop://") as link:
        assert link.read_available() == b""
        assert link.read(0.01) == b""
        decoder = PcFrameDecoder()
        link.write(b"Am0")
        assert decoder.feed(link.read_available()) == []
        link.write(b"9Ac")
        assert decoder.feed(link.read(1.0)) == [AltitudeMetres(9)]


def test_socket_url_on_loopback() -> None:
    with socket.create_server(("127.0.0.1", 0)) as server:
        host, port = server.getsockname()
        with SerialLink.open(f"socket://{host}:{port}") as link:
            peer, _ = server.accept()
            with peer:
                peer.sendall(b"l:\n")
                assert link.read(5.0) == b"l:\n"
                link.write(b"T000")
                assert peer.recv(16) == b"T000"


def test_refused_socket_is_a_link_error() -> None:
    with socket.create_server(("127.0.0.1", 0)) as server:
        port = server.getsockname()[1]
    with pytest.raises(LinkError, match="Connection refused"):
        open_serial(f"socket://127.0.0.1:{port}")


def test_fileno_wakes_select_on_a_pty_and_is_none_on_loop() -> None:
    with PtyPair() as pair, SerialLink.open(pair.pc_path) as pc, \
            SerialLink.open(pair.dut_path) as dut:
        descriptor = dut.fileno()
        assert descriptor is not None
        assert select.select([descriptor], [], [], 0) == ([], [], [])
        pc.write(b"S026")
        assert select.select([descriptor], [], [], 5.0)[0] == [descriptor]
        assert dut.read_available() == b"S026"
    with SerialLink.open("loop://") as loop:
        assert loop.fileno() is None


def test_io_on_a_closed_link_is_a_link_error() -> None:
    link = SerialLink.open("loop://")
    link.close()
    with pytest.raises(LinkError, match="write failed"):
        link.write(b"T111")
    with pytest.raises(LinkError, match="read failed"):
        link.read_available()
    with PtyPair() as pair:
        link = SerialLink.open(pair.pc_path)
        link.close()
        with pytest.raises(LinkError, match=f"^serial link {pair.pc_path}: fileno failed"):
            link.fileno()
        with pytest.raises(LinkError, match="read failed"):
            link.read(0.1)


def test_injected_noise_reaches_only_the_chosen_end_and_is_skipped() -> None:
    with PtyPair() as pair, SerialLink.open(pair.pc_path) as pc, \
            SerialLink.open(pair.dut_path) as dut:
        pair.inject("pc", b"\x00\xffgarbage\n")
        dut.write(encode(TriggerAck(True)))
        decoder = DutLineDecoder()
        assert read_until(pc, decoder, 1) == [TriggerAck(True)]
        assert decoder.skipped_bytes > 0
        assert dut.read(0.1) == b""
        with pytest.raises(ValueError, match="inject"):
            pair.inject("board", b"x")
