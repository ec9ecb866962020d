"""ros2 launch's signals to its processes go out without reaping them (gh-87744)."""

import asyncio
import signal
import subprocess
import sys
import types
from asyncio import base_subprocess

import pytest

from slip_ros.nodes.launch_signals import signal_without_reaping

pytestmark = pytest.mark.skipif(
    sys.platform == "win32" or sys.version_info >= (3, 13), reason="mended in CPython 3.13"
)


@pytest.fixture
def transport_class(monkeypatch):
    """asyncio's subprocess transport class, its methods given back after the test."""
    cls = base_subprocess.BaseSubprocessTransport
    for name in ("send_signal", "terminate", "kill"):
        monkeypatch.setattr(cls, name, getattr(cls, name))
    return cls


def _signalled(sig, method, monkeypatch) -> int:
    """The exit code asyncio reports for a `sleep` sent ``sig`` by ``method`` of its
    transport, while subprocess.Popen.poll (which would reap it) fails if called."""

    async def run():
        proc = await asyncio.create_subprocess_exec("sleep", "30")
        with monkeypatch.context() as m:
            m.setattr(subprocess.Popen, "poll", lambda self: pytest.fail("Popen.poll reaps"))
            if method == "send_signal":
                proc._transport.send_signal(sig)
            else:
                getattr(proc._transport, method)()
        return await asyncio.wait_for(proc.wait(), 10)

    return asyncio.run(run())


@pytest.mark.parametrize(
    "sig, method",
    [(signal.SIGINT, "send_signal"), (signal.SIGTERM, "terminate"), (signal.SIGKILL, "kill")],
)
def test_a_signal_reaches_the_process_without_polling_it(transport_class, monkeypatch, sig, method):
    assert signal_without_reaping(transport_class)
    assert _signalled(sig, method, monkeypatch) == -sig


def test_without_it_the_signal_polls_the_process(transport_class, monkeypatch):
    """What launch meets on this Python: Popen.poll, which can reap a process that has
    just exited before asyncio's child watcher does (it then reports 255)."""
    with pytest.raises(pytest.fail.Exception, match="Popen.poll reaps"):
        _signalled(signal.SIGINT, "send_signal", monkeypatch)


def test_a_process_gone_already_is_no_error(transport_class):
    """Signalled after it exited (its watcher not yet told): nothing to do, no error."""
    signal_without_reaping(transport_class)
    gone = subprocess.Popen(["true"])
    gone.wait()  # reaped: its pid names no process now
    transport = types.SimpleNamespace(_proc=gone, _check_proc=lambda: None)
    transport_class.send_signal(transport, signal.SIGINT)
