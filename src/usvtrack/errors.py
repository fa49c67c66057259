"""Exceptions. Every user mistake is a :class:`UsvtrackError` whose message is one line that names
the field, the value received and what is allowed; the CLI prints it without a traceback."""

from __future__ import annotations

import difflib
from collections.abc import Iterable


class UsvtrackError(Exception):
    """Base class of every error usvtrack raises on purpose."""


class ConfigError(UsvtrackError, ValueError):
    """An invalid scenario or sweep field.

    Parameters
    ----------
    field : str
        Dotted path of the field (``"simulation.dt"``); may be empty and filled in by
        :meth:`within` as the error travels up through nested tables.
    value : object
        The value received.
    allowed : str
        What is allowed, as a phrase (``"must be > 0"``).
    """

    def __init__(self, field: str, value, allowed: str):
        self.field, self.value, self.allowed = field, value, allowed
        super().__init__(self._text())

    def _text(self) -> str:
        shown = _show(self.value)
        return f"{self.field} = {shown}: {self.allowed}" if self.field else f"{shown}: {self.allowed}"

    def within(self, prefix: str) -> "ConfigError":
        """Return the same error with ``prefix`` prepended to the field path."""
        if not prefix:
            return self
        sep = "" if self.field.startswith("[") else "."
        field = f"{prefix}{sep}{self.field}" if self.field else prefix
        return type(self)(field, self.value, self.allowed)


class UnknownComponentError(ConfigError):
    """A ``kind`` (or other name) that is not registered; the message suggests the closest name."""

    @classmethod
    def make(cls, field: str, value, known: Iterable[str], what: str) -> "UnknownComponentError":
        known = sorted(known)
        return cls(field, value, f"unknown {what}{did_you_mean(value, known)} (allowed: {', '.join(known)})")


class UnknownFieldError(ConfigError):
    """A key (option, table or coefficient name) that does not exist where it is used."""

    @classmethod
    def make(cls, field: str, value, known: Iterable[str], what: str) -> "UnknownFieldError":
        known = list(known)
        return cls(field, value, f"unknown {what}{did_you_mean(field.rsplit('.', 1)[-1], known)} "
                                 f"({'options' if what.startswith('option') else 'allowed'}: {', '.join(known) or 'none'})")


class ScenarioFileError(UsvtrackError):
    """A scenario or sweep file that is missing or is not valid TOML."""


def did_you_mean(value, known: Iterable[str]) -> str:
    """``"; did you mean 'x'?"`` for the closest of ``known``, or ``""``."""
    if not isinstance(value, str):
        return ""
    close = difflib.get_close_matches(value, list(known), n=1, cutoff=0.6)
    return f"; did you mean {close[0]!r}?" if close else ""


def _show(value) -> str:
    text = repr(value)
    return text if len(text) <= 80 else text[:77] + "..."
