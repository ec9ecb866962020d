"""The robustness study over several processes: its configurations dealt over forked
workers, their rows gathered in the configurations' order."""

from __future__ import annotations

from ...planning.table import LookupTable
from .settings import Row, StudySettings
from .study import Study

__all__ = ["run_parallel"]


def _worker(settings, table, configs, queue, index):
    try:

        def progress(k, total, alive, lanes):
            queue.put(("progress", index, k, alive))

        rows = Study(settings, table, configs).run(progress)
        queue.put(("done", index, rows))
    except Exception as exc:  # noqa: BLE001 - reported to the parent, which raises it
        queue.put(("error", index, f"{type(exc).__name__}: {exc}"))


def run_parallel(
    settings: StudySettings, table: LookupTable, jobs: int = 1, progress=None
) -> list[Row]:
    """The study with its configurations dealt over ``jobs`` processes (fork).  The
    results do not depend on jobs: every random number is drawn from (seed, run, stride).
    progress(done, total, alive): strides done summed over the processes."""
    configs = settings.configs()
    jobs = max(1, min(int(jobs), len(configs)))
    if jobs == 1:

        def one(k, total, alive, lanes):
            if progress:
                progress(k, total, alive)

        return Study(settings, table, configs).run(one)
    import multiprocessing as mp

    ctx = mp.get_context("fork")
    queue = ctx.Queue()
    parts = [configs[j::jobs] for j in range(jobs)]
    procs = [
        ctx.Process(target=_worker, args=(settings, table, part, queue, j), daemon=True)
        for j, part in enumerate(parts)
    ]
    for p in procs:
        p.start()
    done = [0] * jobs
    alive = [len(part) * settings.runs for part in parts]
    results = [None] * jobs
    try:
        while any(r is None for r in results):
            try:
                kind, j, *payload = queue.get(timeout=5.0)
            except Exception:  # noqa: BLE001 - queue.Empty: is every process still there?
                dead = [j for j, p in enumerate(procs) if not p.is_alive() and results[j] is None]
                if dead:
                    raise RuntimeError(
                        f"study process {dead[0]} ended without a result "
                        f"(exit code {procs[dead[0]].exitcode})"
                    ) from None
                continue
            if kind == "error":
                raise RuntimeError(f"study process {j}: {payload[0]}")
            if kind == "done":
                results[j] = payload[0]
                done[j] = settings.strides
                alive[j] = 0
            else:
                done[j], alive[j] = payload
            if progress:
                progress(sum(done), jobs * settings.strides, sum(alive))
    finally:
        for p in procs:
            if p.is_alive():
                p.terminate()
            p.join()
    order = {c: i for i, c in enumerate(configs)}
    rows = [r for part in results for r in part]
    return sorted(
        rows,
        key=lambda r: order[(r.sweep, r.policy, r.terrain_known, r.amplitude, r.push, r.noise)],
    )
