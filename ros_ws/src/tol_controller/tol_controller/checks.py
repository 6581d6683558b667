"""Checking values, with one message style for the whole project.

Every check returns the value converted (an int, a float, a 1-D array) or raises ValueError
saying ``NAME: must be WHAT, got VALUE``, NAME being where the value came from (a field, a
config key path such as ``learning.population``, a parameter). Callers that gather values
from a larger whole prefix the path; nothing else rewrites the message. numpy only, so the
controller on a robot, the simulator and the evolution all use it.
"""

from __future__ import annotations

import math
import numbers
import reprlib
from collections.abc import Iterable
from typing import Any

import numpy as np

_SHOWN = 60  # characters of a bad value shown in a message (a 10 MB value makes no good line)
_REPR = reprlib.Repr()
_REPR.maxstring = _REPR.maxother = _SHOWN
_REPR.maxlist = _REPR.maxtuple = _REPR.maxdict = _REPR.maxset = 4
_REPR.maxlevel = 3


def shown(value: Any) -> str:
    """repr(value), cut to a readable length without building the whole of it (a huge list,
    an integer of 5000 digits); always printable ASCII-safe text (repr escapes a lone
    surrogate or a newline in a string)."""
    if isinstance(value, int) and value.bit_length() > 128:
        return f"an integer of about {int(value.bit_length() * 0.30103) + 1} digits"
    try:
        text = _REPR.repr(value)
    except Exception:  # noqa: BLE001 - a value whose repr fails is still named
        text = f"<a {type(value).__name__}>"
    return text if len(text) <= _SHOWN else text[:_SHOWN - 3] + "..."


def _finite(value: Any) -> bool:
    """math.isfinite, False for an integer beyond the float range (10**400) as well."""
    try:
        return math.isfinite(value)
    except OverflowError:
        return False


def fail(name: str, what: str, value: Any) -> ValueError:
    """The ValueError of a value that is not what it must be (raise it)."""
    return ValueError(f"{name}: must be {what}, got {shown(value)}")


def is_real(value: Any) -> bool:
    """A real number that is not a bool (True is an int in Python)."""
    return isinstance(value, numbers.Real) and not isinstance(value, bool)


def require_int(name: str, value: Any, minimum: int | None = None,
                maximum: int | None = None) -> int:
    """``value`` as an int if it is an integer (not a bool) >= ``minimum`` and <=
    ``maximum``."""
    ok = isinstance(value, numbers.Integral) and not isinstance(value, bool)
    if not ok or (minimum is not None and value < minimum) or (
            maximum is not None and value > maximum):
        bounds = [f">= {minimum}"] * (minimum is not None) + [f"<= {maximum}"] * (
            maximum is not None)
        raise fail(name, "an integer" + (f" {' and '.join(bounds)}" if bounds else ""), value)
    return int(value)


def require_number(name: str, value: Any, minimum: float | None = None,
                   strict: bool = False, maximum: float | None = None) -> float:
    """``value`` as a float if it is a finite number (not a bool) within the bounds:
    >= ``minimum`` (> with ``strict``) and <= ``maximum``."""
    ok = is_real(value) and _finite(value)
    if ok and minimum is not None:
        ok = value > minimum if strict else value >= minimum
    if ok and maximum is not None:
        ok = value <= maximum
    if not ok:
        bounds = []
        if minimum is not None:
            bounds.append(f"{'>' if strict else '>='} {minimum:g}")
        if maximum is not None:
            bounds.append(f"<= {maximum:g}")
        raise fail(name, "a finite number" + (" " + " and ".join(bounds) if bounds else ""),
                   value)
    return float(value)


def require_probability(name: str, value: Any) -> float:
    """``value`` as a float if it is a number in [0, 1]."""
    if not (is_real(value) and 0.0 <= value <= 1.0):
        raise fail(name, "a probability in [0, 1]", value)
    return float(value)


def require_bool(name: str, value: Any) -> bool:
    """``value`` if it is True or False (not 0, 1 or a string)."""
    if not isinstance(value, bool):
        raise fail(name, "true or false", value)
    return value


def require_choice(name: str, value: Any, choices: Iterable[str]) -> str:
    """``value`` if it is one of ``choices``."""
    choices = tuple(choices)
    if not (isinstance(value, str) and value in choices):
        raise fail(name, "one of " + ", ".join(choices), value)
    return value


def require_finite_vector(name: str, values: Any) -> np.ndarray:
    """``values`` as a 1-D float array with every entry finite; the message names the first
    bad entry (``x0[3]: must be finite, got nan``)."""
    try:
        array = np.asarray(values, dtype=float)
    except (TypeError, ValueError, OverflowError):
        raise fail(name, "a vector of numbers", values) from None
    if array.ndim != 1:
        raise ValueError(f"{name}: must be a 1-D vector, got shape {array.shape}")
    bad = np.flatnonzero(~np.isfinite(array))
    if bad.size:
        raise fail(f"{name}[{bad[0]}]", "finite", float(array[bad[0]]))
    return array
