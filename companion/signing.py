"""MAVLink 2 signing keys for ``--signing-key HEX|FILE``.

The key is the 32-byte secret the autopilot holds too (PX4: set through MAVLink's
SETUP_SIGNING by a ground station; ArduPilot: MAVProxy's ``signing setup PASSPHRASE``, whose
key is SHA-256 of the passphrase, i.e. ``printf %s PASSPHRASE | sha256sum``). Given as 64 hex
digits, or as a file holding either those digits or the 32 raw bytes.
"""

from __future__ import annotations

import re
from pathlib import Path

KEY_BYTES = 32
_HEX = re.compile(r"[0-9a-fA-F]{64}")


def load_signing_key(text: str) -> bytes:
    """The 32-byte key from hex digits or a file; ValueError (one line, no key echoed) if bad."""
    candidate = text.strip()
    if _HEX.fullmatch(candidate):
        return bytes.fromhex(candidate)
    path = Path(candidate).expanduser()
    if not path.is_file():
        raise ValueError("--signing-key must be 64 hex digits or a file holding the key "
                         f"(no such file: {path})")
    data = path.read_bytes()
    stripped = data.strip()
    if _HEX.fullmatch(stripped.decode("ascii", errors="replace")):
        return bytes.fromhex(stripped.decode("ascii"))
    if len(data) == KEY_BYTES:
        return data
    raise ValueError(f"signing key file {path} holds neither 64 hex digits nor "
                     f"{KEY_BYTES} raw bytes ({len(data)} bytes)")
