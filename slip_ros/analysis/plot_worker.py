"""The bag read, and the analysis figures drawn, in worker processes beside the rest of
the analysis.

On Linux `analyze` starts a :class:`PlotWorker` first: a forked process that reads the
bag (the ``read`` function it is given) and sends the events back while `analyze` loads
the stance kernel (:func:`load_stance_kernel`), then imports the plotting modules while
the strides are rebuilt, and, handed the figures (:meth:`PlotWorker.draw`), draws them
in as many processes as there are CPUs (it forks again, up to one per figure) while
`analyze` writes its tables.  Without figures to draw it ends after the read.
Without ``os.fork`` (or on another system) the bag is read and the figures drawn in the
calling process, one after the other, with the same results.  The garbage collector is
frozen across each fork (the children never scan, so never copy, the memory they share).

A job is (key, the name of a function of :mod:`slip_ros.analysis.plots`, its arguments);
its result is (key, the function's return value or None, the ValueError's message or
None): a ValueError is the figure's own refusal (a map that cannot be made), reported,
while any other exception is a failure, raised again in the caller with the worker's
traceback (and so is one of the read function).
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import struct
import sys
import threading
import traceback

__all__ = ["PlotWorker", "WorkerError", "load_stance_kernel"]

#: relative drawing times (measured on a 1,000-stride bag, the map's strides computed
#: beforehand; a path of many passes costs more), to share the figures between the
#: drawing processes
_COST = {"plot_energy": 2.8, "plot_apexes": 2.5, "plot_map": 2.1, "plot_path": 1.7}


class WorkerError(RuntimeError):
    """A figure failed in the worker (its traceback in the message), or the worker died."""


def _run(jobs: list) -> list:
    """Draw ``jobs`` here: [(key, value or None, ValueError message or None)]."""
    from . import plots

    out = []
    for key, name, args, kwargs in jobs:
        try:
            out.append((key, getattr(plots, name)(*args, **kwargs), None))
        except ValueError as exc:
            out.append((key, None, str(exc)))
    return out


def load_stance_kernel() -> None:
    """Load the stance kernel (numba's import, its cache: about 0.4 s) through one stride
    of the batch map, as the analysis and the map call it."""
    import numpy as np

    from ..model.batch import stride_batch

    stride_batch(np.array([1.0]), np.array([1.3]), np.array([0.2]), 80.0)


def _warm_up() -> None:
    """Load what the first figure of a process would (the plotting modules, fonts, the
    mathtext parser), ahead of the data."""
    from . import plots

    fig = plots.figure((1.0, 1.0))
    ax = fig.add_subplot()
    ax.set_title("apex $l_0$ $\\dot x$", fontsize=11)
    ax.semilogy([0.0, 1.0], [1e-12, 1e-9])
    fig.canvas.draw()


def _fork() -> int:
    """os.fork() with the garbage collector frozen across it: in the child everything
    from before stays frozen, in the parent it is unfrozen again."""
    gc.freeze()
    try:
        pid = os.fork()
    except BaseException:
        gc.unfreeze()
        raise
    if pid != 0:
        gc.unfreeze()
    return pid


def _send(fd: int, value) -> None:
    data = pickle.dumps(value, protocol=pickle.HIGHEST_PROTOCOL)
    with os.fdopen(os.dup(fd), "wb") as f:
        f.write(struct.pack("<Q", len(data)) + data)


def _send_jobs(fd: int, jobs: list) -> None:
    """Send ``jobs`` to ``fd`` and close it (the worker gone: results() says how it ended)."""
    try:
        _send(fd, jobs)
    except BrokenPipeError:
        pass
    finally:
        os.close(fd)


def _receive(fd: int):
    with os.fdopen(os.dup(fd), "rb") as f:
        head = f.read(8)
        if len(head) < 8:
            raise EOFError("the other end closed")
        (n,) = struct.unpack("<Q", head)
        data = f.read(n)
    if len(data) < n:
        raise EOFError("the other end closed mid-message")
    return pickle.loads(data)


def _share(jobs: list, n: int) -> list[list]:
    """``n`` groups of about equal drawing time (the longest first, to the lightest)."""
    groups, loads = [[] for _ in range(n)], [0.0] * n
    for job in sorted(jobs, key=lambda j: -_COST.get(j[1], 2.0)):
        i = loads.index(min(loads))
        groups[i].append(job)
        loads[i] += _COST.get(job[1], 2.0)
    return groups


def _cpus() -> int:
    if hasattr(os, "sched_getaffinity"):
        return len(os.sched_getaffinity(0))
    return os.cpu_count() or 1


def _draw_shared(jobs: list) -> list:
    """Draw ``jobs`` in this process and forked ones, one per CPU at most, sharing them
    by drawing time."""
    mine, *theirs = _share(jobs, max(1, min(len(jobs), _cpus())))
    others = []
    try:
        for group in theirs:
            r, w = os.pipe()
            try:
                pid = _fork()
            except OSError:  # no more processes: drawn here
                os.close(r)
                os.close(w)
                mine += group
                continue
            if pid == 0:  # another drawing process
                os.close(r)
                _serve_once(group, w)
            os.close(w)
            others.append((pid, r))
        done = _run(mine)
        for _, r in others:
            done += _answer(_receive(r))
    finally:
        for pid, r in others:
            os.close(r)
            os.waitpid(pid, 0)
    return done


def _answer(reply):
    if isinstance(reply, str):
        raise WorkerError(reply)
    return reply


def _serve_once(jobs: list, fd: int) -> None:
    """In a forked process: draw ``jobs``, send the results (or the failure) to ``fd``,
    exit."""
    code = 0
    try:
        try:
            reply = _run(jobs)
        except BaseException:
            reply, code = traceback.format_exc(), 1
        _send(fd, reply)
    finally:
        os._exit(code)


def _serve(read, plots: bool, jobs_fd: int, results_fd: int) -> None:
    """The worker: run ``read`` (if any) and answer its value, then, with ``plots``,
    import and warm the plotting, wait for the jobs, draw them, answer, exit (also when
    the caller closes the jobs pipe without sending any)."""
    code, failed, sending = 0, None, None
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C: the caller reports it
        if read is not None:
            try:
                reply = ("read", read())
            except BaseException:
                reply, code = traceback.format_exc(), 1
            if code or not plots:
                _send(results_fd, reply)
                return
            # sent from a thread as the caller takes it (a pipe holds 64 kB), the
            # plotting imported meanwhile
            sending = threading.Thread(target=_send, args=(results_fd, reply), daemon=True)
            sending.start()
        try:
            _warm_up()
        except Exception:  # told when the jobs come
            failed = traceback.format_exc()
        try:
            jobs = _receive(jobs_fd)
        except EOFError:
            return
        if sending is not None:  # taken: the jobs come after it (and before any fork)
            sending.join()
        try:
            reply = failed or _draw_shared(jobs)
        except WorkerError as exc:
            reply = str(exc)
        except BaseException:
            reply = traceback.format_exc()
        code = int(isinstance(reply, str))
        _send(results_fd, reply)
    finally:
        os._exit(code)


class PlotWorker:
    """Reads the bag and draws the analysis figures in forked processes (Linux), or here.

    Start it first: ``read`` (a function of no arguments, its value picklable) runs in
    the worker at once, :meth:`read` returns its value; with ``plots`` the worker then
    imports the plotting (beside the caller's work), :meth:`draw` hands it the jobs,
    :meth:`results` waits for them; :meth:`close` ends it unused."""

    def __init__(self, forked: bool | None = None, read=None, plots: bool = True):
        if forked is None:
            forked = sys.platform.startswith("linux") and hasattr(os, "fork")
        self._pid = None
        self._jobs: list | None = None
        self._keys: list = []
        self._read, self._plots = read, plots
        self._sending: threading.Thread | None = None
        if not forked:
            return
        jobs_r, jobs_w = os.pipe()
        results_r, results_w = os.pipe()
        sys.stdout.flush()
        sys.stderr.flush()
        try:
            pid = _fork()
        except OSError:
            for fd in (jobs_r, jobs_w, results_r, results_w):
                os.close(fd)
            return
        if pid == 0:
            os.close(jobs_w)
            os.close(results_r)
            _serve(read, plots, jobs_r, results_w)
        os.close(jobs_r)
        os.close(results_w)
        self._pid, self._jobs_w, self._results_r = pid, jobs_w, results_r

    def read(self):
        """The value of the ``read`` function (run in the worker, or here now); WorkerError
        when it failed in the worker (its traceback in the message) or the worker died."""
        if self._read is None:
            raise ValueError("PlotWorker.read(): the worker was given no read function")
        if not self.forked:
            return self._read()
        try:
            reply = _receive(self._results_r)
        except EOFError:
            reply = None
        if isinstance(reply, tuple) and reply[0] == "read":
            if not self._plots:  # its work is done: it has ended or is ending
                self._end()
            return reply[1]
        self._end()
        if reply is None:
            raise WorkerError(f"the worker ended without the bag's events ({self._how})")
        raise WorkerError(reply)

    def _join(self) -> None:
        """Wait for the jobs to be sent (or refused: the worker died)."""
        if self._sending is not None:
            self._sending.join()
            self._sending = None

    def _end(self) -> None:
        """Wait for the worker to end (it has answered or died); its exit in ``_how``."""
        if self._jobs_w is not None:
            os.close(self._jobs_w)
            self._jobs_w = None
        os.close(self._results_r)
        _, status = os.waitpid(self._pid, 0)
        self._pid = None
        code = os.waitstatus_to_exitcode(status)
        self._how = f"killed by signal {-code}" if code < 0 else f"exit status {code}"

    @property
    def forked(self) -> bool:
        return self._pid is not None

    def draw(self, jobs: list) -> None:
        """Hand over the jobs [(key, plots function name, args, kwargs)]: sent from a
        thread (the pipe takes them as fast as the worker reads), the caller goes on."""
        self._keys = [job[0] for job in jobs]
        if not self.forked:
            self._jobs = jobs
            return
        fd, self._jobs_w = self._jobs_w, None
        self._sending = threading.Thread(target=_send_jobs, args=(fd, jobs), daemon=True)
        self._sending.start()

    def results(self) -> list:
        """The jobs' results [(key, value or None, ValueError message or None)], in the
        jobs' order; WorkerError when a figure failed otherwise or the worker died."""
        if not self.forked:
            jobs, self._jobs = self._jobs or [], None
            return _run(jobs)
        self._join()
        try:
            reply = _receive(self._results_r)
        except EOFError:
            reply = None
        finally:
            self._end()
        if reply is None:
            raise WorkerError(f"the drawing process ended without the figures ({self._how})")
        done = {r[0]: r for r in _answer(reply)}
        return [done[k] for k in self._keys]

    def close(self) -> None:
        """End the worker unused (nothing to draw, or the caller failed): stopped, not
        waited for to finish its warm-up or its figures."""
        if not self.forked:
            return
        if self._jobs_w is not None:
            os.close(self._jobs_w)
            self._jobs_w = None
        os.close(self._results_r)
        os.kill(self._pid, signal.SIGKILL)  # its figures, if any, are not wanted any more
        os.waitpid(self._pid, 0)
        self._pid = None
        self._join()  # the jobs' pipe broken, if they were still being sent
