"""The analysis figures drawn in worker processes beside the rest of the analysis.

matplotlib draws on one core and its import alone takes about 0.4 s, so `analyze` starts a
:class:`PlotWorker` before it reads the bag: on Linux, with the stance kernel loaded (the
analysis and the Fig. 7 map both run it), a forked process that imports the plotting
modules while the bag is read, then, handed the figures (:meth:`PlotWorker.draw`), draws
them in as many processes as there are CPUs (it forks again, up to one per figure)
while `analyze` writes its tables.
Without ``os.fork`` (or on another system) the figures are drawn in the calling
process, one after the other, with the same results.  The garbage collector is frozen
across each fork (the children never scan, so never copy, the memory they share).

A job is (key, the name of a function of :mod:`slip_ros.analysis.plots`, its arguments);
its result is (key, the function's return value or None, the ValueError's message or
None): a ValueError is the figure's own refusal (a map that cannot be made), reported,
while any other exception is a failure, raised again in the caller with the worker's
traceback.
"""

from __future__ import annotations

import gc
import os
import pickle
import signal
import struct
import sys
import traceback

__all__ = ["PlotWorker", "WorkerError"]

#: relative drawing times (measured on a 1,000-stride bag; a path of many passes costs
#: more), to share the figures between the drawing processes
_COST = {"plot_map": 3.0, "plot_apexes": 2.6, "plot_energy": 2.4, "plot_path": 1.8}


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


def _load_kernel() -> None:
    """Load the stance kernel (numba's import, its cache) through one stride of the batch
    map, as the analysis and the map call it."""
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


def _serve(jobs_fd: int, results_fd: int) -> None:
    """The worker: import and warm the plotting, wait for the jobs, draw them, answer,
    exit (also when the caller closes the jobs pipe without sending any)."""
    code, failed = 0, None
    try:
        signal.signal(signal.SIGINT, signal.SIG_DFL)  # Ctrl-C: the caller reports it
        try:
            _warm_up()
        except Exception:  # told when the jobs come
            failed = traceback.format_exc()
        try:
            jobs = _receive(jobs_fd)
        except EOFError:
            return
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
    """Draws the analysis figures in forked processes (Linux), or here.

    Start it early (its imports overlap the caller's work); :meth:`draw` hands it the
    jobs, :meth:`results` waits for them, :meth:`close` ends it unused."""

    def __init__(self, forked: bool | None = None):
        if forked is None:
            forked = sys.platform.startswith("linux") and hasattr(os, "fork")
        self._pid = None
        self._jobs: list | None = None
        self._keys: list = []
        if not forked:
            return
        _load_kernel()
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
            _serve(jobs_r, results_w)
        os.close(jobs_r)
        os.close(results_w)
        self._pid, self._jobs_w, self._results_r = pid, jobs_w, results_r

    @property
    def forked(self) -> bool:
        return self._pid is not None

    def draw(self, jobs: list) -> None:
        """Hand over the jobs [(key, plots function name, args, kwargs)]."""
        self._keys = [job[0] for job in jobs]
        if not self.forked:
            self._jobs = jobs
            return
        try:
            _send(self._jobs_w, jobs)
        except BrokenPipeError:  # the worker is gone: results() says how it ended
            pass
        finally:
            os.close(self._jobs_w)
            self._jobs_w = None

    def results(self) -> list:
        """The jobs' results [(key, value or None, ValueError message or None)], in the
        jobs' order; WorkerError when a figure failed otherwise or the worker died."""
        if not self.forked:
            jobs, self._jobs = self._jobs or [], None
            return _run(jobs)
        try:
            reply = _receive(self._results_r)
        except EOFError:
            reply = None
        finally:
            os.close(self._results_r)
            _, status = os.waitpid(self._pid, 0)
            self._pid = None
        if reply is None:
            code = os.waitstatus_to_exitcode(status)
            how = f"killed by signal {-code}" if code < 0 else f"exit status {code}"
            raise WorkerError(f"the drawing process ended without the figures ({how})")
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
