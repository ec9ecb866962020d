"""Stopping ros2 CLI processes (support.ros2cli.CliProcess) as users and `ros2 launch` do,
timing the stop, and what a clean stop leaves: a bag whose MCAP file has its summary."""

import os
import signal
import subprocess
import time
from pathlib import Path

#: a second signal this long after the first reaches the node while it closes (ros2
#: launch sends its SIGINT a few ms after the terminal's)
GAP = 0.02
#: s from the first signal to the end of the process group: a generous guard (the
#: executables take about 0.5 s here)
EXIT_GUARD = 5.0


def child_pid(proc, command: str, timeout: float = 20.0) -> int:
    """The pid of the child process of PROC's command whose command line holds COMMAND
    (`ros2 run slip_ros sim`'s node: "lib/slip_ros/sim")."""
    deadline = time.monotonic() + timeout
    while time.monotonic() < deadline:
        children = subprocess.run(
            ["pgrep", "-P", str(proc.popen.pid)], capture_output=True, text=True
        ).stdout.split()
        for pid in children:
            try:
                args = Path(f"/proc/{pid}/cmdline").read_bytes().replace(b"\0", b" ")
            except OSError:
                continue
            if command.encode() in args:
                return int(pid)
        assert proc.alive(), proc.output()[-3000:]
        time.sleep(0.05)
    raise AssertionError(f"{proc.command}: no child process {command!r} within {timeout} s")


def wait_for_output(proc, text: str, timeout: float = 60.0) -> None:
    """Until TEXT is in PROC's output (it must stay alive meanwhile)."""
    deadline = time.monotonic() + timeout
    while text not in proc.output():
        assert proc.alive(), f"{proc.command} exited early:\n{proc.output()[-3000:]}"
        assert time.monotonic() < deadline, f"no {text!r} within {timeout} s:\n{proc.output()}"
        time.sleep(0.05)


def stop_timed(proc, signals=("INT",), pid: int | None = None) -> float:
    """Send SIGNALS, GAP s apart -- "INT" to PROC's process group (Ctrl-C), "TERM" to the
    process PID (`kill PID`), "TERM..." to PID every GAP s until the group has ended (a
    SIGTERM at whatever moment of the shutdown, interpreter exit included) -- and wait
    for the group to end; returns the s from the first signal to its end.  A group
    still there EXIT_GUARD + 10 s after is killed (PROC.killed is then True)."""

    def send(name: str) -> None:
        try:
            if name == "INT":
                os.killpg(proc.pgid, signal.SIGINT)
            else:
                os.kill(pid, signal.SIGTERM)
        except ProcessLookupError:
            pass  # already gone: its exit status tells how

    def ended() -> bool:  # poll() reaps the command: its zombie would keep the group alive
        return proc.popen.poll() is not None and not proc.group_alive()

    started = time.monotonic()
    deadline = started + EXIT_GUARD + 10.0
    for i, name in enumerate(signals):
        if i:
            time.sleep(GAP)
        send(name.rstrip("."))
        while name.endswith("...") and not ended() and time.monotonic() < deadline:
            time.sleep(GAP)
            send("TERM")
    while not ended() and time.monotonic() < deadline:
        time.sleep(0.01)
    took = time.monotonic() - started
    if proc.group_alive():
        proc.killed = True
        proc.left = group_processes(proc.pgid)
        os.killpg(proc.pgid, signal.SIGKILL)
    proc.popen.wait(timeout=10)
    proc._out.close()
    return took


def group_processes(pgid: int) -> str:
    """`ps` lines of the processes of the process group PGID."""
    ps = subprocess.run(["ps", "-eo", "pid,pgid,stat,etime,args"], capture_output=True, text=True)
    return "\n".join(line for line in ps.stdout.splitlines()[1:] if line.split()[1] == str(pgid))


def mcap_summary(bag: Path):
    """The summary section of BAG's MCAP file read with the mcap library, None when the
    file has none (its writer never closed it)."""
    from mcap.reader import make_reader

    [mcap] = sorted(Path(bag).glob("*.mcap"))
    with open(mcap, "rb") as fh:
        return make_reader(fh).get_summary()
