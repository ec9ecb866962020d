"""The planner's compiled stance kernel (``model.stance_jit``), loaded in a thread of its
own from the start of the process, while rclpy and the node start beside it.

The batch stride map the planner refines its commands on integrates the stance with a
numba kernel: loaded from numba's on-disk cache in about 0.2 s, or, on the first start
after an install or an update (a colcon build compiles it into the install tree
already), compiled in about 2.5 s of CPU.  Until it is ready the planner plans with the
kernel's interpreted code (``model.stance_py``: the same numbers bit for bit, about
0.3 ms a stride, 25-70 ms for a first apex) from the compilation's start (``usable``),
so its first strides need not wait for the compilation; a load from the cache is waited
for (0.2-0.4 s after the start), so that in real time the first command is not planned
slowly.
What happens goes to the planner's log: "compiling the stance kernel ...", then "stance
kernel compiled in X s (Y s of CPU) ..." or "stance kernel loaded from its cache ... in
X s"; the node says when it plans on the interpreted code.

No rclpy and no numba at import: :func:`start` is called before either is imported.
"""

from __future__ import annotations

import os
import threading
import time

__all__ = ["KernelLoad", "start", "LOAD_TIMEOUT"]

#: s of wall time a start waits at most for the kernel before it is refused (the
#: compilation takes about 3 s here, 10 s on a loaded 2-core machine)
LOAD_TIMEOUT = 300.0


class KernelLoad:
    """The stance kernel loaded or compiled in a thread of its own, started at once.

    ``ready`` is set when it is done (``error`` holds what went wrong, if anything);
    ``seconds`` (wall, imports included) says how long after the start, ``compiled``
    whether it was compiled rather than loaded.  Messages go to the
    ``(level, text)`` sink given to :meth:`log_to`; those before it are kept for it."""

    def __init__(self):
        self.ready = threading.Event()
        #: set once the kernel can plan: when it is ready, or once its compilation started
        #: (its interpreted code plans meanwhile: :meth:`interpret_meanwhile`)
        self.usable = threading.Event()
        self.error: BaseException | None = None
        self.compiled = False
        self.seconds = 0.0
        self.cache_dir: str | None = None
        self._lock = threading.Lock()
        self._sink = None
        self._kept: list[tuple[str, str]] = []
        self._started = time.monotonic()
        # not a daemon: a process that ends meanwhile (a refused start, Ctrl-C) waits for
        # it rather than tearing LLVM down under a compilation
        self.thread = threading.Thread(target=self._run, name="stance-kernel")
        self.thread.start()

    def log_to(self, sink) -> None:
        """Send the messages (``sink(level, text)``, level "info" or "warning") to
        ``sink``, those said so far first."""
        with self._lock:
            self._sink = sink
            kept, self._kept = self._kept, []
        for level, text in kept:
            sink(level, text)

    def _say(self, level: str, text: str) -> None:
        with self._lock:
            sink = self._sink
            if sink is None:
                self._kept.append((level, text))
                return
        sink(level, text)

    def _run(self) -> None:
        try:
            from numba.core import event

            from ...model import stance_jit, stance_py  # noqa: F401 - the interpreted twin

            if stance_jit.CACHE_PROBLEM:
                self._say("warning", stance_jit.CACHE_PROBLEM)
            else:
                self.cache_dir = stance_jit.run_stances.stats.cache_path
            where = f"cached in {self.cache_dir}" if self.cache_dir else "not cached"
            why = "the first start after an install or an update" if self.cache_dir else "no cache"

            def compiling():
                self._say("info", f"compiling the stance kernel ({why}: about 3 s of CPU; {where})")
                _yield_cpu()  # the interpreted planning and the other nodes go first
                self.usable.set()  # a compilation: plan on the interpreted code meanwhile

            watch = _compile_watch(stance_jit.run_stances, compiling)
            began, cpu0 = time.monotonic(), time.thread_time()
            with event.install_listener("numba:compile", watch):
                stance_jit.warm_up()
            took, cpu = time.monotonic() - began, time.thread_time() - cpu0
            self.compiled = watch.compiling
            self.seconds = time.monotonic() - self._started
            if self.compiled:
                self._say(
                    "info", f"stance kernel compiled in {took:.1f} s ({cpu:.1f} s of CPU), {where}"
                )
            else:
                self._say("info", f"stance kernel loaded from {self.cache_dir} in {took:.2f} s")
        except Exception as exc:  # noqa: BLE001 - handed to the planner, which refuses
            self.error = exc
        finally:
            self.ready.set()
            self.usable.set()
        if self.error is None:
            # the scalar map's integrator for the planner's predictions, imported now that
            # numba has loaded much of it (0.3 s of CPU), not by the first prediction
            # inside the apex callback
            from ...model.stride import preload_integrator

            preload_integrator()

    def interpret_meanwhile(self) -> bool:
        """Until the compiled kernel is ready, integrate stances with its interpreted code
        (``model.batch.interpret_stances_until``: the same numbers); True if it is not
        ready yet.  Call once :attr:`usable` is set."""
        if self.ready.is_set():
            return False
        from ...model.batch import interpret_stances_until

        interpret_stances_until(self.ready)
        return True

    def wait(self, timeout: float = LOAD_TIMEOUT) -> None:
        """Block until the kernel is ready; RuntimeError if that failed or took longer than
        ``timeout`` s since the start."""
        self.ready.wait(max(0.0, timeout - (time.monotonic() - self._started)))
        self.check(timeout, self.ready)

    def wait_usable(self, timeout: float = LOAD_TIMEOUT) -> None:
        """Block until the kernel can plan (:attr:`usable`: its interpreted code at
        least); RuntimeError as :meth:`wait`."""
        self.usable.wait(max(0.0, timeout - (time.monotonic() - self._started)))
        self.check(timeout)

    def check(self, timeout: float = LOAD_TIMEOUT, event: threading.Event | None = None) -> None:
        """RuntimeError if loading or compiling the kernel failed, or if ``event``
        (:attr:`usable` by default) is not set ``timeout`` s after the start; nothing
        while it is still on its way."""
        if self.error is not None:
            raise RuntimeError(
                "the stance kernel could not be loaded or compiled: "
                f"{type(self.error).__name__}: {self.error}"
            ) from self.error
        event = self.usable if event is None else event
        if not event.is_set() and time.monotonic() - self._started > timeout:
            raise RuntimeError(f"the stance kernel was not loaded or compiled within {timeout:g} s")


#: the compiling thread's nice value (Linux: a thread's own), from its compilation's start
COMPILE_NICE = 10


def _yield_cpu() -> None:
    """Lower this thread's CPU priority to COMPILE_NICE (Linux sets it per thread): on
    two busy cores the first apexes' interpreted planning, the sim and the recorder get
    the CPU before the compilation.  Nothing where the system has no per-thread nice."""
    try:
        tid = threading.get_native_id()
        os.setpriority(
            os.PRIO_PROCESS, tid, max(os.getpriority(os.PRIO_PROCESS, tid), COMPILE_NICE)
        )
    except (AttributeError, OSError):
        pass


def _compile_watch(dispatcher, on_compile):
    """A numba event listener (``numba:compile``) calling ``on_compile()`` once, when numba
    starts compiling ``dispatcher`` (its cache missed); its ``compiling`` is True then.
    Built here, not at import: numba is imported in the kernel's thread."""
    from numba.core import event

    class CompileWatch(event.Listener):
        compiling = False

        def on_start(self, ev):
            if ev.data.get("dispatcher") is dispatcher and not self.compiling:
                self.compiling = True
                on_compile()

        def on_end(self, ev):
            pass

    return CompileWatch()


_shared: KernelLoad | None = None
_shared_lock = threading.Lock()


def start() -> KernelLoad:
    """The process's kernel load, started by the first call (the planner's process and
    the demo call it first thing; a Planner built without it starts it itself)."""
    global _shared
    with _shared_lock:
        if _shared is None:
            _shared = KernelLoad()
        return _shared
