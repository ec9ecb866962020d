"""Nodes as processes of their own (`python -m slip_ros.nodes.NAME`), stopped as a user
stops them (Ctrl-C to the process group), and what they must have said on the way out."""

import os
import signal
import subprocess
import sys
import time


def node_command(name, *args) -> list[str]:
    """The command line of the node NAME as its own process: python -m slip_ros.nodes.NAME ARGS."""
    return [sys.executable, "-m", f"slip_ros.nodes.{name}", *args]


def run_node(name, *args, timeout=60, env=None, **kwargs) -> subprocess.CompletedProcess:
    """The node NAME run to its end (a bad start, --help, a bounded run): node_command in
    this process's environment (or ENV), text output captured, killed after TIMEOUT s."""
    return subprocess.run(
        node_command(name, *args),
        env=dict(os.environ) if env is None else env,
        capture_output=True,
        text=True,
        timeout=timeout,
        **kwargs,
    )


def ros_args(**params) -> list[str]:
    """["--ros-args", "-p", "NAME:=VALUE", ...] for PARAMS, in their order."""
    args = ["--ros-args"]
    for name, value in params.items():
        args += ["-p", f"{name}:={value}"]
    return args


class Process:
    """``python -m slip_ros.nodes.NAME ARGS`` in its own session and process group (as
    ``setsid``), output (stdout and stderr) to a file in TMP_PATH; the environment this
    process's (or ENV), unbuffered."""

    def __init__(self, tmp_path, name, *args, env=None):
        env = dict(os.environ if env is None else env, PYTHONUNBUFFERED="1")
        env.setdefault("AMENT_PREFIX_PATH", sys.prefix)
        self.log = tmp_path / f"{name}-{time.monotonic_ns()}.log"
        self._out = open(self.log, "w")
        self.popen = subprocess.Popen(
            node_command(name, *args),
            env=env,
            stdin=subprocess.DEVNULL,
            stdout=self._out,
            stderr=subprocess.STDOUT,
            start_new_session=True,
        )

    def output(self) -> str:
        if not self._out.closed:
            self._out.flush()
        return self.log.read_text(errors="replace")

    def wait_output(self, text, timeout=30.0) -> None:
        deadline = time.monotonic() + timeout
        while text not in self.output():
            assert self.popen.poll() is None, (
                f"exited with {self.popen.returncode}: {self.output()}"
            )
            assert time.monotonic() < deadline, f"no {text!r} within {timeout} s: {self.output()}"
            time.sleep(0.05)

    def interrupt(self, times=1, gap=0.0) -> None:
        """Ctrl-C to the process group, ``times`` times ``gap`` s apart."""
        for i in range(times):
            if i:
                time.sleep(gap)
            try:
                os.killpg(self.popen.pid, signal.SIGINT)
            except ProcessLookupError:
                pass

    def stop(self, timeout=15.0):
        """Ctrl-C, then SIGKILL after timeout; the exit status (None if killed)."""
        if self.popen.poll() is None:
            self.interrupt()
        try:
            code = self.popen.wait(timeout)
        except subprocess.TimeoutExpired:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait(5)
            code = None
        self._out.close()
        return code


def stop_all(procs) -> list:
    """Stop each of PROCS (Process.stop), in order: [(proc, exit status or None)]."""
    return [(proc, proc.stop()) for proc in procs]


def check_exits(stopped, killed_ok=False) -> None:
    """Each (proc, code) of stop_all: no traceback in its output, and exit status 0 (or,
    KILLED_OK, killed after its Ctrl-C timeout, or 0 on its own before)."""
    for proc, code in stopped:
        out = proc.output()
        assert "Traceback" not in out, out[-3000:]
        if killed_ok:
            assert code in (0, None) or proc.popen.returncode == 0, out[-3000:]
        else:
            assert code == 0, out[-3000:]
