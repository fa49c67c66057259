"""Typed, validated configuration: the machinery behind every scenario table.

A component (vessel, reference, disturbance, controller, observer, and the ``[initial]``,
``[simulation]`` and ``[metrics]`` tables) is a frozen dataclass whose fields are declared with
:func:`option`. The annotation gives the type, the metadata the unit, the SPEC reference and the
allowed range. :meth:`Component.from_table` turns a TOML table into an instance and rejects unknown
keys, wrong types and out-of-range values with a one-line :class:`~usvtrack.errors.ConfigError`.
:meth:`Component.to_table` gives back the fully resolved table. Construction from Python goes
through the same checks (``__post_init__``).

Components of one section are looked up by name in a :class:`Registry`; adding a controller means
writing its class and decorating it with ``@CONTROLLERS.register``.
"""

from __future__ import annotations

import dataclasses
import math
import numbers
import types
import typing
from collections.abc import Callable, Mapping
from typing import Any, ClassVar, Literal

from .errors import ConfigError, UnknownComponentError, UnknownFieldError, UsvtrackTypeError, did_you_mean

#: A 3-vector (one value per axis x, y, psi or surge, sway, yaw). A scalar is broadcast.
Vec3 = tuple[float, float, float]
#: The value of a parameter that is derived from others unless given explicitly.
AUTO = "auto"
Auto = Literal["auto"]


def option(default, doc: str, *, unit: str = "", spec: str = "", gt=None, ge=None, lt=None,
           le=None, finite: bool = True, choices: Callable[[], tuple[str, ...]] | None = None):
    """Declare a component field.

    Parameters
    ----------
    default
        Default value (the SPEC default where SPEC gives one).
    doc : str
        One-line description, shown by ``usvtrack list --options`` and in docs/scenarios.md.
    unit : str
        SI unit of the value (``"s"``, ``"m"``, ``"N"``), empty if dimensionless.
    spec : str
        Where SPEC.md defines it (``"E29"``, ``"§10 #9"``).
    gt, ge, lt, le : float, optional
        Bounds, applied to every element.
    finite : bool
        Reject ``inf``/``nan`` (``False`` allows ``inf``, e.g. "no saturation").
    choices : callable, optional
        For ``str`` fields whose allowed values come from a registry at run time.
    """
    meta = dict(doc=doc, unit=unit, spec=spec, gt=gt, ge=ge, lt=lt, le=le, finite=finite,
                choices=choices)
    if isinstance(default, (dict, list)):
        return dataclasses.field(default_factory=lambda: type(default)(default), metadata=meta)
    return dataclasses.field(default=default, metadata=meta)


# ---------------------------------------------------------------------------------------------
# Coercion of one value to a declared type


def _type_name(tp) -> str:
    if tp is float:
        return "a number"
    if tp is int:
        return "an integer"
    if tp is bool:
        return "true or false"
    if tp is str:
        return "a string"
    origin = typing.get_origin(tp)
    if origin is Literal:
        return "one of " + ", ".join(repr(a) for a in typing.get_args(tp))
    if tp == Vec3:
        return "a number or a list of 3 numbers"
    if origin is tuple:
        return "a list of numbers"
    if origin in (dict, Mapping):
        return "a table of numbers"
    if origin in (typing.Union, types.UnionType):
        return " or ".join(_type_name(a) for a in typing.get_args(tp))
    return getattr(tp, "__name__", str(tp))


#: Integer options are used as int64 in the compiled loop: |n| <= INT_MAX.
INT_MAX = 2**63 - 1


def is_number(value) -> bool:
    """Whether ``value`` is a real number: ``int``, ``float`` or a NumPy integer or floating
    scalar of any width (``numbers.Real``), but not a boolean."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def _number(value, meta, want_int=False) -> float | int:
    if not is_number(value):
        raise ConfigError("", value, f"must be {'an integer' if want_int else 'a number'}")
    if want_int:
        if not isinstance(value, numbers.Integral):
            value = float(value)
            if not value.is_integer():
                raise ConfigError("", value, "must be an integer")
        value = int(value)
        if abs(value) > INT_MAX:
            raise ConfigError("", value, "is out of range: integers need |n| < 2**63 (about 9.2e18)")
    else:
        try:
            value = float(value)
        except OverflowError:
            raise ConfigError("", value, "is too large for a double-precision number (|x| <= 1.8e308)"
                              + ("" if meta.get("finite", True) else "; write inf for no limit")) from None
        if meta.get("finite", True) and not math.isfinite(value):
            raise ConfigError("", value, "must be finite")
    _check_bounds(value, meta)
    return value


def _listlike(value):
    """``value`` as a list if it is a list, tuple or 1-D NumPy array, else ``None``."""
    if isinstance(value, (list, tuple)):
        return list(value)
    if type(value).__module__ == "numpy" and getattr(value, "ndim", None) == 1:
        return list(value)
    return None


def _scalar(value):
    """A 0-d NumPy array as its element, anything else unchanged."""
    if type(value).__module__ == "numpy" and getattr(value, "ndim", None) == 0 and hasattr(value, "item"):
        return value.item()
    return value


def _check_bounds(value, meta):
    for key, op, text in (("gt", float.__gt__, ">"), ("ge", float.__ge__, ">="),
                          ("lt", float.__lt__, "<"), ("le", float.__le__, "<=")):
        bound = meta.get(key)
        if bound is not None and not op(float(value), float(bound)):
            raise ConfigError("", value, f"must be {text} {bound:g}")


#: How the messages of a value of the wrong type begin (as opposed to a bad value of the right type).
_TYPE_MISMATCH = ("must be a ", "must be an integer", "must be true or false", "must be one of")


def coerce(value, tp, meta: Mapping[str, Any] | None = None):
    """Convert ``value`` (as read from TOML or given from Python) to type ``tp``; raise
    :class:`ConfigError` (with an empty field path) if it does not fit."""
    meta = meta or {}
    origin = typing.get_origin(tp)
    value = _scalar(value)
    if tp is float:
        return _number(value, meta)
    if tp is int:
        return _number(value, meta, want_int=True)
    if tp is bool:
        if type(value).__name__ == "bool_" and type(value).__module__ == "numpy":
            value = bool(value)
        if not isinstance(value, bool):
            raise ConfigError("", value, "must be true or false")
        return value
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError("", value, "must be a string")
        if meta.get("choices") is not None:
            allowed = meta["choices"]()
            if value not in allowed:
                raise UnknownComponentError.make("", value, allowed, "value")
        return value
    if origin is Literal:
        allowed = typing.get_args(tp)
        if any(type(value) is type(a) and value == a for a in allowed):
            return value
        words = ", ".join(repr(a) for a in allowed)
        raise ConfigError("", value, f"must be one of {words}{did_you_mean(value, [str(a) for a in allowed])}")
    if tp == Vec3:
        if is_number(value):
            value = (value,) * 3
        items = _listlike(value)
        if items is None or len(items) != 3:
            raise ConfigError("", value, "must be a number or a list of 3 numbers")
        return tuple(_number(_scalar(v), meta) for v in items)
    if origin is tuple:  # tuple[T, ...]
        item = typing.get_args(tp)[0]
        if is_number(value) or isinstance(value, Mapping):
            value = (value,)
        items = _listlike(value)
        if items is None:
            raise ConfigError("", value, f"must be a list of {'tables' if item is not float else 'numbers'}")
        out = []
        for i, v in enumerate(items):
            try:
                out.append(coerce(v, item, meta))
            except ConfigError as err:
                raise err.within(f"[{i}]") from None
        return tuple(out)
    if origin in (dict, Mapping):
        if not isinstance(value, Mapping):
            raise ConfigError("", value, "must be a table")
        out = {}
        for key, v in value.items():
            try:
                out[str(key)] = _number(v, meta)
            except ConfigError as err:
                raise err.within(str(key)) from None
        return out
    if origin in (typing.Union, types.UnionType):
        errors = []
        for alternative in typing.get_args(tp):
            try:
                return coerce(value, alternative, meta)
            except ConfigError as err:
                errors.append(err)
        # Report the bound or range violation if the value had the right type for one alternative.
        for err in errors:
            if not err.allowed.startswith(_TYPE_MISMATCH):
                raise err
        raise ConfigError("", value, f"must be {_type_name(tp)}")
    if isinstance(tp, type) and dataclasses.is_dataclass(tp) and issubclass(tp, Component):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError("", value, "must be a table")
        return tp.from_table(value)
    raise TypeError(f"unsupported option type {tp!r}")  # a programming error, not a user error


# ---------------------------------------------------------------------------------------------
# Components


class Checked(type):
    """Metaclass of dataclasses built from user input: a wrong call (an unknown keyword, a missing
    required field, too many positional arguments) raises a usvtrack error naming the field, with
    did-you-mean, instead of Python's bare ``TypeError``."""

    def __call__(cls, *args, **kwargs):
        fields = [f for f in dataclasses.fields(cls) if f.init]
        names = [f.name for f in fields]
        if len(args) > len(names):
            raise UsvtrackTypeError(f"{cls.__name__}() takes at most {len(names)} positional arguments "
                                    f"({len(args)} given); pass options by name")
        for key in kwargs:
            if key not in names:
                what = f"option of {cls.kind!r}" if getattr(cls, "kind", "") else f"option of {cls.__name__}"
                raise UnknownFieldError.make(key, kwargs[key], names, what)
        positional = set(names[:len(args)])
        for key in kwargs:
            if key in positional:
                raise UsvtrackTypeError(f"{cls.__name__}(): {key} given twice (by position and by name)")
        for f in fields:
            if (f.name not in positional and f.name not in kwargs and f.default is dataclasses.MISSING
                    and f.default_factory is dataclasses.MISSING):
                raise ConfigError(f.name, None, f"is required by {cls.__name__}")
        return super().__call__(*args, **kwargs)


@dataclasses.dataclass(frozen=True)
class Component(metaclass=Checked):
    """Base of every configurable piece. Subclasses are frozen dataclasses of :func:`option` fields.

    Class attributes
    ----------------
    kind : str
        Name under which the class is registered (the ``kind`` value in a scenario file).
    summary : str
        One line shown by ``usvtrack list``.
    switches : tuple of int
        Entries of the component's packed parameter vector whose value picks a code path of its
        kernels (a flag, an enumeration). Specialised loops and lock-step lanes compile their
        values in (:func:`usvtrack.sim.special.compiled_in`).
    exponents : tuple of int
        Entries that are exponents of :func:`usvtrack.ops.fpow`, compiled in the same way where
        their value is one of :data:`usvtrack.sim.special.EXPONENTS`.
    """

    kind: ClassVar[str] = ""
    summary: ClassVar[str] = ""
    switches: ClassVar[tuple[int, ...]] = ()
    exponents: ClassVar[tuple[int, ...]] = ()

    def __post_init__(self):
        hints = _hints(type(self))
        for f in dataclasses.fields(self):
            try:
                value = coerce(getattr(self, f.name), hints[f.name], f.metadata)
            except ConfigError as err:
                raise err.within(f.name) from None
            object.__setattr__(self, f.name, value)
        self.check()

    def check(self) -> None:
        """Cross-field validation; raise ``ConfigError(field_name, value, allowed)``."""

    @classmethod
    def options(cls) -> list[dataclasses.Field]:
        """The declared fields, in order."""
        return list(dataclasses.fields(cls))

    @classmethod
    def from_table(cls, table: Mapping[str, Any]):
        """Build from a TOML table (without its ``kind`` key); unknown keys are errors."""
        if not isinstance(table, Mapping):
            raise ConfigError("", table, "must be a table")
        names = [f.name for f in dataclasses.fields(cls)]
        for key in table:
            if key not in names:
                what = f"option of {cls.kind!r}" if cls.kind else f"option of [{cls.__name__}]"
                raise UnknownFieldError.make(key, table[key], names, what)
        return cls(**dict(table))

    def to_table(self) -> dict[str, Any]:
        """The resolved table: every option with its value (TOML-ready)."""
        out = {}
        for f in dataclasses.fields(self):
            value = getattr(self, f.name)
            if isinstance(value, Component):
                value = value.to_table()
            elif isinstance(value, tuple):
                value = [v.to_table() if isinstance(v, Component) else v for v in value]
            elif isinstance(value, dict):
                value = dict(value)
            out[f.name] = value
        return out

    def replace(self, **changes):
        """A copy with some options changed (validated again)."""
        return dataclasses.replace(self, **changes)


def _hints(cls) -> dict[str, Any]:
    cached = cls.__dict__.get("_usvtrack_hints")
    if cached is None:
        cached = typing.get_type_hints(cls, localns={"Vec3": Vec3, "Auto": Auto})
        cls._usvtrack_hints = cached
    return cached


class Registry:
    """Components of one scenario section, by name.

    Parameters
    ----------
    section : str
        Scenario table name (``"controller"``).
    what : str
        Noun used in messages (``"controller"``).
    kind_key : str
        Key that selects the component in the table (``"kind"``, or ``"model"`` for vessels).
    default : str, optional
        Kind used when the table does not name one.
    """

    def __init__(self, section: str, what: str, kind_key: str = "kind", default: str | None = None):
        self.section, self.what, self.kind_key, self.default = section, what, kind_key, default
        self._classes: dict[str, type[Component]] = {}

    def register(self, cls):
        """Class decorator: make ``cls`` available under ``cls.kind``."""
        if not cls.kind:
            raise TypeError(f"{cls.__name__} has no kind")
        self._classes[cls.kind] = cls
        return cls

    def __contains__(self, kind) -> bool:
        return kind in self._classes

    def __iter__(self):
        return iter(sorted(self._classes))

    def kinds(self) -> tuple[str, ...]:
        return tuple(sorted(self._classes))

    def get(self, kind) -> type[Component]:
        """The class registered as ``kind``; unknown names raise with a suggestion."""
        try:
            return self._classes[kind]
        except (KeyError, TypeError):
            raise UnknownComponentError.make(f"{self.section}.{self.kind_key}", kind, self._classes,
                                             self.what) from None

    def build(self, table: Mapping[str, Any] | None):
        """Instantiate the component a scenario table describes."""
        table = dict(table or {})
        if self.kind_key not in table and self.default is None:
            raise ConfigError(f"{self.section}.{self.kind_key}", None,
                              f"is required (allowed: {', '.join(self.kinds())})")
        kind = table.pop(self.kind_key, self.default)
        cls = self.get(kind)
        try:
            return cls.from_table(table)
        except UnknownFieldError as err:
            raise self._with_owners(err).within(self.section) from None
        except ConfigError as err:
            raise err.within(self.section) from None

    def _with_owners(self, err: UnknownFieldError) -> UnknownFieldError:
        """``err`` naming the kinds of this registry that do have the unknown option, if any."""
        owners = [k for k, c in sorted(self._classes.items())
                  if any(f.name == err.field for f in dataclasses.fields(c))]
        if not owners:
            return err
        return UnknownFieldError(err.field, err.value, f"{err.allowed}; {self.what}s with it: {', '.join(owners)}")

    def table(self, component: Component) -> dict[str, Any]:
        """Resolved table of ``component`` including its kind key."""
        return {self.kind_key: component.kind, **component.to_table()}
