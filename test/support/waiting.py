"""Waiting in a test for what another thread or process does, with a bound."""

import time


def wait_for(predicate, timeout, what, poll=0.005):
    """Poll PREDICATE every POLL s until it is true; AssertionError after TIMEOUT s,
    naming WHAT was waited for."""
    deadline = time.monotonic() + timeout
    while not predicate():
        if time.monotonic() > deadline:
            raise AssertionError(f"timed out after {timeout} s waiting for {what}")
        time.sleep(poll)
