"""A fixture's factory that closes what it made when the test is over."""

import contextlib


@contextlib.contextmanager
def closing_all(factory):
    """Yields make(*args, **kwargs) -> factory(*args, **kwargs), remembered; on exit each
    made thing's close() is called, in the order they were made."""
    made = []

    def make(*args, **kwargs):
        thing = factory(*args, **kwargs)
        made.append(thing)
        return thing

    try:
        yield make
    finally:
        for thing in made:
            thing.close()
