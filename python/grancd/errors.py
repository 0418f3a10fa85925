"""Exceptions raised by grancd.

The native module maps its errors onto these classes, so Python code and Rust code raise the
same types: input errors (a parameter out of range, a malformed mesh) become :class:`ConfigError`,
failures of a computation (an inverted element, a failed factorisation, a solver that did not
converge) become :class:`SolverError`.
"""

from __future__ import annotations


class GrancdError(Exception):
    """Base class of every error raised by grancd."""


class ConfigError(GrancdError, ValueError):
    """An input value outside its allowed range; the message names the parameter, its value and
    the allowed range."""


class SolverError(GrancdError, RuntimeError):
    """A computation that could not be completed (inverted element, failed factorisation, no
    convergence); the message names the step, particle and element or contact at fault."""


def check_range(
    name: str,
    value: float,
    *,
    low: float | None = None,
    high: float | None = None,
    low_inclusive: bool = False,
    high_inclusive: bool = False,
) -> float:
    """Return ``value`` as a float if it is finite and inside the given range, else raise
    :class:`ConfigError` naming ``name``, the value and the allowed range."""
    parts = []
    if low is not None:
        parts.append(f"{low:g} {'<=' if low_inclusive else '<'} {name}")
    if high is not None:
        parts.append(f"{name} {'<=' if high_inclusive else '<'} {high:g}")
    allowed = " and ".join(parts) if parts else f"{name} finite"
    try:
        x = float(value)
    except (TypeError, ValueError, OverflowError):  # OverflowError: an int beyond 1.8e308
        raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: {allowed})") from None
    ok = x == x and x not in (float("inf"), float("-inf"))
    if ok and low is not None:
        ok = x >= low if low_inclusive else x > low
    if ok and high is not None:
        ok = x <= high if high_inclusive else x < high
    if not ok:
        raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: {allowed})")
    return x


def check_int(name: str, value: int, *, low: int, high: int | None = None) -> int:
    """Return ``value`` if it is an integer in ``[low, high]``, else raise :class:`ConfigError`."""
    allowed = f"integer {name} >= {low}" + (f" and <= {high}" if high is not None else "")
    if (
        isinstance(value, bool)
        or not isinstance(value, (int,))
        and not (hasattr(value, "__index__"))
    ):
        raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: {allowed})")
    v = int(value)
    if v < low or (high is not None and v > high):
        raise ConfigError(f"invalid value for `{name}`: {value!r} (allowed: {allowed})")
    return v
