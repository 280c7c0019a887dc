import subprocess
import sys


def test_help_lists_every_subcommand():
    from remus_cosim.runner.cli import SUBCOMMANDS

    out = subprocess.run([sys.executable, "-m", "remus_cosim.runner.cli", "--help"],
                         capture_output=True, text=True, check=True).stdout
    for name in SUBCOMMANDS:
        assert name in out
