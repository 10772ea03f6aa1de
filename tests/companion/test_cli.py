"""The CLI shell: help, and a missing subcommand is a usage error."""

import subprocess
import sys

from companion.cli import main


def test_help_lists_the_program() -> None:
    result = subprocess.run([sys.executable, "-m", "companion.cli", "--help"],
                            capture_output=True, text=True, check=False)
    assert result.returncode == 0
    assert "hil-landing" in result.stdout


def test_no_subcommand_is_a_usage_error(capsys) -> None:
    assert main([]) == 2
    assert "usage" in capsys.readouterr().out
