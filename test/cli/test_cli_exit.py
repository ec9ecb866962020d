"""`slip-ros analyze` ending without the interpreter's teardown: only when the process is
the command itself (the slip-ros script or python -m slip_ros.cli), with its output and
exit status those of main() returning in a program that called it."""

import json
import subprocess
import sys

import numpy as np

from slip_ros.bag import BagWriter
from slip_ros.bag.writer import TopicInfo
from slip_ros.cli import dispatch


def _bag(path):
    """A bag without the sim's topics: analyze reports it and exits 1."""
    with BagWriter(path, [TopicInfo("/a", "std_msgs/msg/Float64")]) as w:
        for k in range(50):
            w.write("/a", b"\x00\x01\x00\x00" + np.float64(k).tobytes(), 1000 * k)
    return path


def test_a_program_calling_main_is_not_the_command():
    assert not dispatch._is_the_command()  # pytest's process
    assert dispatch.NO_TEARDOWN == {"analyze"}


def test_the_command_ends_with_mains_output_and_status(tmp_path):
    bag = _bag(tmp_path / "bag")
    args = ["analyze", str(bag), "--json", "--no-plots", "--out", str(tmp_path / "out")]
    as_command = subprocess.run(
        [sys.executable, "-m", "slip_ros.cli", *args], capture_output=True, text=True
    )
    code = (
        "import sys; from slip_ros.cli import dispatch; rc = dispatch.main(sys.argv[1:]); "
        "print('returned', rc, dispatch._is_the_command(), file=sys.stderr); sys.exit(rc)"
    )
    as_program = subprocess.run([sys.executable, "-c", code, *args], capture_output=True, text=True)
    assert as_command.returncode == as_program.returncode == 1, as_command.stderr
    assert as_command.stdout == as_program.stdout
    assert json.loads(as_command.stdout)["topics"] == {"/a": 50}
    assert "no topic /slip/apex" in as_command.stderr
    assert as_program.stderr.endswith("returned 1 False\n")  # main() returned to its caller
    assert as_program.stderr.startswith(as_command.stderr)
