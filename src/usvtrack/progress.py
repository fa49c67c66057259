"""Progress display for long work (runs, sweeps, reproduction) on stderr."""

from __future__ import annotations

import sys

from . import interrupts


class Progress:
    """A progress bar on stderr (tqdm) that appears only for work longer than a second."""

    def __init__(self, total: int, desc: str, unit: str, *, quiet: bool = False):
        from tqdm import tqdm

        self.bar = tqdm(total=total, desc=desc, unit=unit, unit_scale=total > 10_000, delay=1.0,
                        disable=quiet, file=sys.stderr, dynamic_ncols=True, leave=False)
        self.done, self.unit = 0, unit

    def to(self, done: int, total: int | None = None):
        """Show ``done`` units finished (the signature of ``simulate``'s progress callback); a
        stop that a signal requested and that was lost is raised here
        (:func:`usvtrack.interrupts.check`)."""
        interrupts.check()
        self.bar.update(done - self.done)
        self.done = done

    def add(self, n: int = 1):
        self.to(self.done + n)

    def close(self):
        self.bar.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()
