"""The figures' worker processes (slip_ros.analysis.plot_worker): the same results forked
as drawn in the calling process, in the jobs' order when two processes share them; a
figure's ValueError reported, any other failure raised with the worker's traceback; a
worker that dies or is not needed leaves no process behind; the figures shared between
the drawing processes by their drawing time."""

import os
import signal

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
    assert [j[0] for j in _share(jobs, 2)[0]][0] == "plot_map"  # the longest first
