"""Instance numbers are exclusive across processes (campaign workers) and die with them."""

from __future__ import annotations

import subprocess
import sys
import textwrap
from pathlib import Path

from companion.launch import acquire_instance


def test_lowest_free_number_and_reuse_after_release(tmp_path: Path) -> None:
    a = acquire_instance("px4", lock_dir=tmp_path)
    b = acquire_instance("px4", lock_dir=tmp_path)
    other_kind = acquire_instance("ardupilot", lock_dir=tmp_path)
    assert (a.number, b.number, other_kind.number) == (0, 1, 0)
    a.release()
    a.release()  # twice is harmless
    assert acquire_instance("px4", lock_dir=tmp_path).number == 0


def test_another_process_holding_an_instance_is_skipped_until_it_exits(tmp_path: Path) -> None:
    holder = subprocess.Popen([sys.executable, "-c", textwrap.dedent(f"""
        import sys
        from pathlib import Path
        from companion.launch import acquire_instance
        print(acquire_instance("px4", lock_dir=Path({str(tmp_path)!r})).number, flush=True)
        sys.stdin.readline()
    """)], stdin=subprocess.PIPE, stdout=subprocess.PIPE, text=True)
    assert holder.stdout.readline().strip() == "0"
    mine = acquire_instance("px4", lock_dir=tmp_path)
    assert mine.number == 1
    mine.release()
    holder.kill()        # no clean release: the kernel drops the lock with the process
    holder.wait()
    assert acquire_instance("px4", lock_dir=tmp_path).number == 0
