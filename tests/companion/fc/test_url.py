import pytest

from companion.fc import FcEndpoint, parse_fc_url


@pytest.mark.parametrize("url, expected", [
    ("udpin://127.0.0.1:14540", FcEndpoint("udpin", host="127.0.0.1", port=14540)),
    ("udpin://:14540", FcEndpoint("udpin", host="0.0.0.0", port=14540)),
    ("udpin://127.0.0.1:0", FcEndpoint("udpin", host="127.0.0.1", port=0)),
    ("udp://:14540", FcEndpoint("udpin", host="0.0.0.0", port=14540)),
    ("udpout://10.0.0.2:14550", FcEndpoint("udpout", host="10.0.0.2", port=14550)),
    ("tcp://localhost:5760", FcEndpoint("tcp", host="localhost", port=5760)),
    ("tcpout://127.0.0.1:5760", FcEndpoint("tcp", host="127.0.0.1", port=5760)),
    ("udpin://[::1]:14540", FcEndpoint("udpin", host="::1", port=14540)),
    ("serial:///dev/ttyACM0:921600", FcEndpoint("serial", device="/dev/ttyACM0", baudrate=921600)),
    ("serial:///dev/ttyUSB0", FcEndpoint("serial", device="/dev/ttyUSB0", baudrate=57600)),
    ("serial://COM3:115200", FcEndpoint("serial", device="COM3", baudrate=115200)),
])
def test_parses_mavsdk_style_urls(url: str, expected: FcEndpoint) -> None:
    assert parse_fc_url(url) == expected


@pytest.mark.parametrize("url, fragment", [
    ("127.0.0.1:14540", "expected udpin://"),
    ("udpin:127.0.0.1:14540", "expected udpin://"),   # mavutil's spelling, not MAVSDK's
    ("http://127.0.0.1:80", "unknown scheme 'http'"),
    ("udpin://127.0.0.1", "expected udpin://"),
    ("udpin://127.0.0.1:70000", "port must be an integer 0-65535"),
    ("udpin://127.0.0.1:abc", "port must be"),
    ("udpout://:14550", "needs a host"),
    ("tcp://127.0.0.1:0", "port 0 is only valid for udpin"),
    ("serial://", "needs a device"),
    ("serial:///dev/ttyUSB0:0", "baud rate must be"),
])
def test_bad_urls_are_one_line_value_errors(url: str, fragment: str) -> None:
    with pytest.raises(ValueError) as info:
        parse_fc_url(url)
    assert fragment in str(info.value) and "\n" not in str(info.value)


def test_canonical_form_round_trips() -> None:
    for url in ("udpin://0.0.0.0:14540", "tcp://127.0.0.1:5760", "serial:///dev/ttyS0:57600",
                "udpout://[::1]:14550"):
        assert str(parse_fc_url(url)) == url
        assert parse_fc_url(str(parse_fc_url(url))) == parse_fc_url(url)
