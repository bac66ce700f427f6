"""The one settings layer every configuration of the project uses.

Two levels:

- **checks** (:func:`quantity`, :func:`check_number`, :func:`check_values` (arrays),
  :func:`check_integer`, :func:`check_flag`, :func:`check_choice`, :func:`check_keys`): one
  value, one array or one table, with a one-line error naming the parameter and its allowed
  range. Values with a unit are numbers in that unit, astropy Quantities, or strings with a unit
  ("1.4 Gyr", "10 km"), all converted to the unit asked for; "inf" and "-inf" are numbers too.
- **declarative settings**: a frozen dataclass deriving from :class:`Settings` whose fields are
  declared with :func:`number`, :func:`integer`, :func:`flag`, :func:`choice`, :func:`numbers`,
  :func:`text` or :func:`table`. Each field is checked and converted (to SI) when the object is
  made; :meth:`Settings.from_dict` rejects unknown keys; :meth:`Settings.to_toml` /
  :meth:`Settings.from_toml` round-trip through TOML (tomli-w writes, tomllib reads), and an
  error while reading a file names the file::

      @dataclass(frozen=True)
      class Numerics(Settings):
          TABLE: ClassVar[str] = "numerics"
          courant: float = number(1.0, low=1e-6, high=10.0)
          dt_max: float = number(0.1, "s", low=0.0, low_open=True)

      Numerics(dt_max="50 ms").dt_max          # 0.05
      Numerics.from_toml("run.toml")           # "run.toml: numerics.courant must be in ..."
"""
from __future__ import annotations

import dataclasses
import math
import tomllib
from dataclasses import dataclass
from pathlib import Path
from typing import Any, ClassVar

import numpy as np

from breakups.atomic import atomic_path
from breakups.inputs import read_text

# ---------------------------------------------------------------------------------------------
# Checks of one value


def quantity(value, unit: str, name: str):
    """``value`` as float (or float array) in ``unit``: a number (taken to be in ``unit``), an
    astropy Quantity, a string with a unit ("1.4 Gyr"), or "inf"/"-inf"."""
    if isinstance(value, bool):
        raise ValueError(f"{name} must be a number{_in(unit)}, got {value!r}")
    if isinstance(value, str):
        text = value.strip()
        if text.lower() in ("inf", "+inf", "-inf"):
            return -math.inf if text.startswith("-") else math.inf
        from astropy import units as u

        try:
            value = u.Quantity(text)
        except (TypeError, ValueError) as exc:
            raise ValueError(f"{name} must be a number or a quantity such as '1.4 Gyr'{_in(unit)}, "
                             f"got {value!r}") from exc
        if value.unit == u.dimensionless_unscaled and unit:
            return float(value.value)
    if isinstance(value, (list, tuple)) and any(hasattr(v, "unit") for v in value):
        from astropy import units as u

        try:
            value = u.Quantity(value)
        except (TypeError, u.UnitsError) as exc:
            raise ValueError(f"{name} must be convertible to {unit}: {exc}") from exc
    if hasattr(value, "unit") and hasattr(value, "to_value"):
        try:
            value = value.to_value(unit)
        except Exception as exc:  # astropy.units.UnitConversionError and friends
            raise ValueError(f"{name} must be convertible to {unit or 'a plain number'}, got unit {value.unit}") from exc
    try:
        arr = np.asarray(value, dtype=np.float64)
    except (TypeError, ValueError) as exc:
        raise ValueError(f"{name} must be a number or an array of numbers{_in(unit)}, got {value!r}") from exc
    return float(arr) if arr.ndim == 0 else arr


def check_values(value, name: str, unit: str = "", low: float | None = None, high: float | None = None, *,
                 low_open: bool = False, high_open: bool = False, allow_inf: bool = False):
    """``value`` (a number or an array; :func:`quantity`) in ``unit``, not empty, every element
    finite and within [low, high] (``low_open``, ``high_open`` exclude the ends); ``allow_inf``
    also accepts +inf when there is no ``high``. Returns the converted value."""
    v = quantity(value, unit, name)
    a = np.asarray(v, float)
    if a.size == 0:
        raise ValueError(f"{name} must not be empty")
    lo = -math.inf if low is None else low
    hi = math.inf if high is None else high
    with np.errstate(invalid="ignore"):
        finite = np.isfinite(a) | ((a == math.inf) if allow_inf and high is None else False)
        ok = finite & ((a > lo) if low_open else (a >= lo)) & ((a < hi) if high_open else (a <= hi))
    if not np.all(ok):
        extra = " or inf" if allow_inf and high is None else ""
        raise ValueError(f"{name} must be {_range(low, high, low_open, high_open)}{_after(unit)}{extra}, "
                         f"got {_show(a)}")
    return v


def check_number(value, name: str, unit: str = "", low: float | None = None, high: float | None = None, *,
                 low_open: bool = False, high_open: bool = False, allow_inf: bool = False) -> float:
    """One number: :func:`check_values` of a scalar, as a float."""
    v = quantity(value, unit, name)
    if np.ndim(v) != 0:
        raise ValueError(f"{name} must be one number{_in(unit)}, got {value!r}")
    return float(check_values(v, name, unit, low, high, low_open=low_open, high_open=high_open,
                              allow_inf=allow_inf))


def check_integer(value, name: str, low: int | None = None, high: int | None = None) -> int:
    """An integer (an integral float is accepted) in [low, high]."""
    try:
        ok = not isinstance(value, bool) and float(value).is_integer()
    except (TypeError, ValueError):
        ok = False
    if not ok:
        raise ValueError(f"{name} must be an integer{_int_range(low, high)}, got {value!r}")
    v = int(value)
    if (low is not None and v < low) or (high is not None and v > high):
        raise ValueError(f"{name} must be an integer{_int_range(low, high)}, got {v}")
    return v


def check_flag(value, name: str) -> bool:
    """True or False (not 0/1 or a string)."""
    if not isinstance(value, (bool, np.bool_)):
        raise ValueError(f"{name} must be true or false, got {value!r}")
    return bool(value)


def check_choice(value, name: str, choices) -> Any:
    """One of ``choices``."""
    if value not in tuple(choices):
        raise ValueError(f"{name} must be one of {', '.join(map(str, choices))}; got {value!r}")
    return value


def check_keys(table: dict, allowed, where: str) -> None:
    """Reject keys of ``table`` not in ``allowed``; ``where`` names the table (and file)."""
    if not isinstance(table, dict):
        raise ValueError(f"{where} must be a table of keys, got {type(table).__name__}")
    unknown = sorted(set(table) - set(allowed))
    if unknown:
        raise ValueError(f"unknown key(s) {', '.join(unknown)} in {where} (allowed: {', '.join(sorted(allowed))})")


def _in(unit: str) -> str:
    return f" in {unit}" if unit else ""


def _after(unit: str) -> str:
    return f" {unit}" if unit else ""


def _range(low, high, low_open=False, high_open=False, *, finite: bool = True) -> str:
    lead = "finite and " if finite else ""
    if low is None and high is None:
        return "finite" if finite else ""
    if high is None:
        return f"{lead}{'>' if low_open else '>='} {low:g}"
    if low is None:
        return f"{lead}{'<' if high_open else '<='} {high:g}"
    return f"in {'(' if low_open else '['}{low:g}, {high:g}{')' if high_open else ']'}"


def _show(a: np.ndarray) -> str:
    """A value in an error message: the number, up to four elements, or a count and the extremes."""
    if a.ndim == 0:
        return f"{float(a):g}"
    flat = a.ravel()
    if flat.size <= 4:
        return np.array2string(flat, precision=6)
    return f"{flat.size} values, e.g. min {np.nanmin(flat):g}, max {np.nanmax(flat):g}"


def _int_range(low, high) -> str:
    return "" if low is None and high is None else " " + _range(low, high, finite=False)


# ---------------------------------------------------------------------------------------------
# Declarative fields


@dataclass(frozen=True)
class Spec:
    """How one field is checked: ``kind`` number/integer/flag/choice/numbers/text/table."""

    kind: str
    unit: str = ""
    low: float | None = None
    high: float | None = None
    low_open: bool = False
    high_open: bool = False
    choices: tuple = ()
    optional: bool = False
    allow_inf: bool = False
    cls: type | None = None

    def check(self, value, name: str):
        if value is None and self.optional:
            return None
        if self.kind == "number":
            return check_number(value, name, self.unit, self.low, self.high,
                                low_open=self.low_open, high_open=self.high_open, allow_inf=self.allow_inf)
        if self.kind == "integer":
            return check_integer(value, name, self.low, self.high)
        if self.kind == "flag":
            return check_flag(value, name)
        if self.kind == "choice":
            return check_choice(value, name, self.choices)
        if self.kind == "text":
            if not isinstance(value, str):
                raise ValueError(f"{name} must be a string, got {value!r}")
            return value
        if self.kind == "numbers":
            v = quantity([] if value is None else value, self.unit, name)
            arr = np.atleast_1d(np.asarray(v, dtype=np.float64))
            if arr.ndim != 1 or not np.all(np.isfinite(arr)):
                raise ValueError(f"{name} must be a list of finite numbers{_in(self.unit)}, got {value!r}")
            return tuple(float(x) for x in arr)
        if self.kind == "table":
            if isinstance(value, dict):
                return self.cls.from_dict(value)
            if not isinstance(value, self.cls):
                raise ValueError(f"{name} must be a {self.cls.__name__} or a table, got {type(value).__name__}")
            return value
        raise AssertionError(self.kind)


def _field(default, spec: Spec, factory=None):
    if factory is not None:
        return dataclasses.field(default_factory=factory, metadata={"spec": spec})
    return dataclasses.field(default=default, metadata={"spec": spec})


def number(default, unit: str = "", *, low: float | None = None, high: float | None = None,
           low_open: bool = False, high_open: bool = False, optional: bool = False, allow_inf: bool = False):
    """A float field in ``unit`` (SI inside), within [low, high]; None allowed if ``optional``,
    +inf if ``allow_inf``."""
    return _field(default, Spec("number", unit, low, high, low_open, high_open, optional=optional,
                                allow_inf=allow_inf))


def integer(default, *, low: int | None = None, high: int | None = None, optional: bool = False):
    """An integer field in [low, high]."""
    return _field(default, Spec("integer", low=low, high=high, optional=optional))


def flag(default: bool):
    """A true/false field."""
    return _field(default, Spec("flag"))


def choice(default, choices, *, optional: bool = False):
    """A field taking one of ``choices``."""
    return _field(default, Spec("choice", choices=tuple(choices), optional=optional))


def numbers(default=(), unit: str = ""):
    """A tuple of finite floats in ``unit``."""
    return _field(tuple(default), Spec("numbers", unit))


def text(default: str):
    """A free string field."""
    return _field(default, Spec("text"))


def table(cls, default=None):
    """A nested :class:`Settings` table of type ``cls``, by default ``default()`` or ``cls()``
    (a dict is converted with ``cls.from_dict``)."""
    return _field(None, Spec("table", cls=cls), factory=default or cls)


# ---------------------------------------------------------------------------------------------
# Settings


@dataclass(frozen=True)
class Settings:
    """Base of the frozen, validated settings dataclasses (module docstring).

    ``TABLE`` names the TOML table in error messages ("numerics.courant must be ...").
    Subclasses put checks that involve several fields in :meth:`_check`.
    """

    TABLE: ClassVar[str] = ""
    #: The ``#`` line that opens the TOML text of :meth:`to_toml` ("" for none).
    HEADER: ClassVar[str] = ""

    def __post_init__(self):
        for f in dataclasses.fields(self):
            spec = f.metadata.get("spec")
            if spec is not None:
                object.__setattr__(self, f.name, spec.check(getattr(self, f.name), self.key(f.name)))
        self._check()

    def _check(self) -> None:
        """Checks across fields (none by default)."""

    @classmethod
    def key(cls, name: str) -> str:
        """The dotted name of field ``name`` in messages: "<TABLE>.<name>"."""
        return f"{cls.TABLE}.{name}" if cls.TABLE else name

    @classmethod
    def keys(cls) -> set:
        return {f.name for f in dataclasses.fields(cls)}

    def to_dict(self) -> dict:
        """Nested plain dict for TOML: nested settings become tables, None values are left out."""
        out = {}
        for f in dataclasses.fields(self):
            v = getattr(self, f.name)
            if isinstance(v, Settings):
                v = v.to_dict()
            elif isinstance(v, tuple):
                v = list(v)
            if v is not None:
                out[f.name] = v
        return out

    @classmethod
    def from_dict(cls, d: dict):
        """Build from a dict like :meth:`to_dict`'s; missing keys take defaults, unknown keys are errors."""
        where = f"[{cls.TABLE}]" if cls.TABLE else cls.__name__
        check_keys(d, cls.keys(), where)
        missing = [f.name for f in dataclasses.fields(cls) if f.name not in d
                   and f.default is dataclasses.MISSING and f.default_factory is dataclasses.MISSING]
        if missing:
            raise ValueError(f"{where} is missing key(s): {', '.join(missing)}")
        return cls(**d)

    def to_toml(self, header: str | None = None) -> str:
        """The complete settings as TOML text (tomli-w), after the ``#`` line ``header``
        (default :attr:`HEADER`)."""
        return to_toml(self.to_dict(), self.HEADER if header is None else header)

    @classmethod
    def from_toml(cls, source):
        """Read a TOML file (path) or TOML text (a string containing a newline); errors name the file."""
        doc, where = read_toml(source)
        try:
            return cls.from_dict(doc)
        except (ValueError, TypeError) as exc:
            raise ValueError(f"{where}: {exc}") from None

    def write_toml(self, path, header: str | None = None) -> Path:
        """Write :meth:`to_toml` atomically."""
        path = Path(path)
        with atomic_path(path) as tmp:
            tmp.write_text(self.to_toml(header))
        return path

    def replace(self, **changes):
        return dataclasses.replace(self, **changes)


# ---------------------------------------------------------------------------------------------
# TOML


def read_toml(source, what: str = "a TOML configuration") -> tuple[dict, str]:
    """(document, where) from a TOML path or TOML text (a string containing a newline); ``what``
    the file should hold goes into the error for a file that is not text."""
    if isinstance(source, str) and "\n" in source:
        text_, where = source, "<text>"
    else:
        where, text_ = str(source), read_text(source, what)
    try:
        return tomllib.loads(text_), where
    except tomllib.TOMLDecodeError as exc:
        raise ValueError(f"{where}: not valid TOML: {exc}") from None


def to_toml(doc: dict, header: str = "") -> str:
    """TOML text of a nested dict (tomli-w; None values dropped, numpy scalars made plain)."""
    import tomli_w

    text_ = tomli_w.dumps(_plain(doc), multiline_strings=False)
    return (f"# {header}\n\n" if header else "") + text_


def _plain(obj):
    if isinstance(obj, dict):
        return {str(k): _plain(v) for k, v in obj.items() if v is not None}
    if isinstance(obj, (list, tuple, np.ndarray)):
        return [_plain(v) for v in obj]
    if isinstance(obj, np.generic):
        return obj.item()
    return obj


__all__ = ["Settings", "Spec", "check_choice", "check_flag", "check_integer", "check_keys", "check_number",
           "choice", "flag", "integer", "number", "numbers", "quantity", "read_toml", "table", "text", "to_toml"]
