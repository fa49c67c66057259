"""Stopping a command: Ctrl-C and SIGTERM, honoured even where their exception is lost.

While a command of the command line runs (:func:`handled`), SIGTERM raises :class:`Terminated`
(exit 143) and Ctrl-C ``KeyboardInterrupt`` (exit 130), so that the cleanup of temporary outputs
runs as for any exception. Python raises a signal's exception at whatever line the main thread is
running, and code that clears errors on its way can lose it (a CI sweep once carried on for
minutes after SIGTERM with nothing on stderr; where its stop went is not known). So the handler
also records the request, and :func:`check`, called at every step of progress
(:class:`usvtrack.progress.Progress`), raises it again until the command has stopped, and an
exception that replaced it on its way ends the command as the stop (:func:`requested`). SIGUSR1
prints every thread's Python stack to stderr and the command carries on (``kill -USR1 <pid>``:
where a command that seems stuck is).
"""

from __future__ import annotations

import contextlib
import faulthandler
import signal
import sys
import threading

_requested = 0          # the stop signal received while a command runs (0: none)


class Terminated(KeyboardInterrupt):
    """SIGTERM, raised like Ctrl-C so that temporary outputs are cleaned up."""


def _stop(signum: int) -> KeyboardInterrupt:
    return Terminated() if signum == getattr(signal, "SIGTERM", None) else KeyboardInterrupt()


def _handler(signum, frame):
    global _requested
    _requested = _requested or signum
    raise _stop(signum)


def requested() -> int:
    """The stop signal received while the command runs (0: none). An exception that follows it is
    taken as its consequence: Numba's dispatcher, hit by the signal's exception while it compiles
    or calls a loop, can raise a ``TypeError`` of its own in its place."""
    return _requested


def check() -> None:
    """Raise the stop requested by a signal if the command has not stopped for it yet (its
    exception was lost on the way). Nothing happens while a stop is being handled (in an
    ``except`` or ``finally`` of it, or a context's exit: the cleanup)."""
    if _requested and not isinstance(sys.exc_info()[1], KeyboardInterrupt):
        raise _stop(_requested)


@contextlib.contextmanager
def handled():
    """While it is open (in the main thread), SIGTERM and Ctrl-C stop the command as above, and
    SIGUSR1 prints every thread's stack. Ctrl-C keeps an ignoring or a foreign handler (a job in
    the background ignores it); SIGUSR1 is taken only while it has its default action."""
    global _requested
    if threading.current_thread() is not threading.main_thread() or not hasattr(signal, "SIGTERM"):
        yield
        return
    previous = {signal.SIGTERM: signal.signal(signal.SIGTERM, _handler)}
    if signal.getsignal(signal.SIGINT) is signal.default_int_handler:
        previous[signal.SIGINT] = signal.signal(signal.SIGINT, _handler)
    dump = hasattr(signal, "SIGUSR1") and signal.getsignal(signal.SIGUSR1) == signal.SIG_DFL
    if dump:
        try:
            faulthandler.register(signal.SIGUSR1, file=sys.stderr, all_threads=True)
        except (AttributeError, ValueError, OSError):   # a stderr without a descriptor (captured)
            dump = False
    _requested = 0
    try:
        yield
    finally:
        if dump:
            faulthandler.unregister(signal.SIGUSR1)
        for signum, handler in previous.items():
            signal.signal(signum, handler)
        _requested = 0


__all__ = ["Terminated", "check", "handled", "requested"]
