"""The figures' worker processes (slip_ros.analysis.plot_worker): the same results forked
as drawn in the calling process, in the jobs' order when two processes share them; the
read function's value from the worker, then the figures (without figures the worker ends
after the read); a figure's ValueError reported, any other failure (or the read's) raised
with the worker's traceback; jobs larger than a pipe handed over while the worker cannot
take them yet; a worker that dies or is not needed leaves no process behind; the figures
shared between the drawing processes by their drawing time."""

import os
import signal
import time

import pytest

from slip_ros.analysis.plot_style import behavior_colours
from slip_ros.analysis.plot_worker import _COST, PlotWorker, WorkerError, _share


@pytest.fixture(autouse=True)
def hang_guard():
    """Fail instead of hanging when a worker never answers."""

    def expired(*_):
        raise TimeoutError("no answer from the plot worker within 120 s")

    old = signal.signal(signal.SIGALRM, expired)
    signal.alarm(120)
    yield
    signal.alarm(0)
    signal.signal(signal.SIGALRM, old)


def _gone(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return True
    return False


# behaviour_colours is one of plots' functions that needs no bag; five jobs, more than the
# drawing processes on a machine of up to four CPUs
LABELS = [["run"], ["jump", "run"], ["shuttle"], ["speed", "height", "x"], ["passive"]]
JOBS = [(f"job{i}", "behavior_colours", (labels,), {}) for i, labels in enumerate(LABELS)]


@pytest.mark.parametrize("forked", [True, False])
def test_results_in_the_jobs_order(forked):
    worker = PlotWorker(forked=forked)
    assert worker.forked is forked
    worker.draw(JOBS)
    got = worker.results()
    assert got == [(f"job{i}", behavior_colours(labels), None) for i, labels in enumerate(LABELS)]
    assert [key for key, _, _ in got] == [key for key, *_ in JOBS]
    worker.close()  # after the results: nothing left to end


def test_a_figures_value_error_is_reported():
    worker = PlotWorker(forked=True)
    # plots' Figure refuses a negative size with a ValueError, as plot_map refuses a map
    worker.draw([*JOBS[:2], ("bad", "Figure", (), {"figsize": (-1.0, 1.0)})])
    got = worker.results()
    assert got[:2] == [(f"job{i}", behavior_colours(LABELS[i]), None) for i in (0, 1)]
    key, value, refused = got[2]
    assert (key, value) == ("bad", None) and "figure size must be positive" in refused


def test_a_failure_is_raised_with_the_workers_traceback():
    worker = PlotWorker(forked=True)
    worker.draw([JOBS[0], ("broken", "plot_apexes", (None, "/nonexistent/apexes.png"), {})])
    with pytest.raises(WorkerError) as info:
        worker.results()
    text = str(info.value)
    assert "Traceback" in text and "AttributeError" in text and "plot_apexes" in text


def test_a_killed_worker_is_reported_not_waited_for():
    worker = PlotWorker(forked=True)
    pid = worker._pid
    os.kill(pid, signal.SIGKILL)
    worker.draw(JOBS)
    with pytest.raises(WorkerError, match="killed by signal 9"):
        worker.results()
    assert _gone(pid)


def test_an_unused_worker_ends_on_close():
    worker = PlotWorker(forked=True)
    pid = worker._pid
    worker.close()
    assert _gone(pid) and not worker.forked
    worker.close()  # twice: nothing to do


def test_figures_shared_by_drawing_time():
    jobs = [(name, name, (), {}) for name in ("plot_path", "plot_apexes", "plot_energy")]
    jobs += [("plot_map", "plot_map", (), {}), ("run1", "plot_path", (), {})]
    for n in (1, 2, 3, 5):
        groups = _share(jobs, n)
        assert len(groups) == n and sorted(j for g in groups for j in g) == sorted(jobs)
        loads = [sum(_COST[j[1]] for j in g) for g in groups]
        assert max(loads) - min(loads) <= max(_COST.values()), (n, loads)
    assert [j[0] for j in _share(jobs, 2)[0]][0] == "plot_energy"  # the longest first


def _where():
    """A read function's value: made in the worker, so with the worker's process id."""
    return ("events", os.getpid())


@pytest.mark.parametrize("forked", [True, False])
def test_read_in_the_worker_then_its_figures(forked):
    worker = PlotWorker(forked=forked, read=_where)
    what, pid = worker.read()
    assert what == "events" and (pid != os.getpid()) is forked
    worker.draw(JOBS)
    assert worker.results() == [
        (f"job{i}", behavior_colours(labels), None) for i, labels in enumerate(LABELS)
    ]


def test_without_figures_the_worker_ends_after_the_read():
    worker = PlotWorker(forked=True, read=_where, plots=False)
    pid = worker._pid
    assert worker.read() == ("events", pid)
    assert _gone(pid) and not worker.forked
    worker.close()


def _broken():
    raise KeyError("no such topic")


def test_a_read_failure_is_raised_with_the_workers_traceback():
    worker = PlotWorker(forked=True, read=_broken)
    pid = worker._pid
    with pytest.raises(WorkerError) as info:
        worker.read()
    text = str(info.value)
    assert "Traceback" in text and "KeyError: 'no such topic'" in text and "_broken" in text
    assert _gone(pid)


def test_a_worker_killed_while_reading_is_reported():
    worker = PlotWorker(forked=True, read=lambda: time.sleep(100))
    pid = worker._pid
    os.kill(pid, signal.SIGKILL)
    with pytest.raises(WorkerError, match="without the bag's events .killed by signal 9"):
        worker.read()
    assert _gone(pid)


def test_jobs_larger_than_a_pipe_are_handed_over_while_the_worker_is_busy():
    """draw() returns while a stopped worker takes nothing (the jobs, about 4 MB, go from
    a thread), and the figures come once it runs again."""
    labels = [f"behaviour {i % 7}" for i in range(400_000)]
    worker = PlotWorker(forked=True)
    os.kill(worker._pid, signal.SIGSTOP)
    try:
        worker.draw([("big", "behavior_colours", (labels,), {}), *JOBS[:1]])
        assert worker._sending.is_alive()  # still sending: the pipe is full
    finally:
        os.kill(worker._pid, signal.SIGCONT)
    got = worker.results()
    assert got == [("big", behavior_colours(labels), None), ("job0", {"run": "tab:blue"}, None)]


def test_a_worker_closed_while_jobs_are_sent_ends_with_the_sending():
    worker = PlotWorker(forked=True)
    pid = worker._pid
    os.kill(pid, signal.SIGSTOP)
    worker.draw([("big", "behavior_colours", ([str(i) for i in range(400_000)],), {})])
    worker.close()  # kills the stopped worker: the sending thread's pipe breaks
    assert _gone(pid) and worker._sending is None
