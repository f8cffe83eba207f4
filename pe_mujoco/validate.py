"""One family of value checks behind every config: scenario, physics, algorithms, runs.

Each check returns the value it accepted (as the type it promises) or raises a
``ConfigError`` whose message starts with ``name``: a scenario field (``n_pursuers``), a
backend option (``substeps``) or a command-line flag (``--noise-sigma``).
"""

from __future__ import annotations

import math
from collections.abc import Sequence
from typing import Any


class ConfigError(ValueError):
    """An invalid configuration value; the message names the field and the allowed values."""


class UnexpectedKeywordError(ConfigError, TypeError):
    """A keyword argument that nothing takes.

    A ``TypeError`` too, worded like Python's own (``got an unexpected keyword argument
    'NAME'``), because wrappers probe an env's options that way and drop the refused ones.
    It holds one message argument, since gymnasium re-raises as ``type(e)(message)``.
    """

    @classmethod
    def naming(cls, who: str, unknown: Sequence[str], allowed: str) -> UnexpectedKeywordError:
        """The error for the ``unknown`` names given to ``who``; ``allowed`` lists the rest.

        Like Python, it names the first unknown argument in call order, then the others.
        """
        first, *more = unknown
        also = f" (also unknown: {', '.join(map(repr, more))})" if more else ""
        return cls(f"{who} got an unexpected keyword argument {first!r}{also}; "
                   f"allowed: {allowed}")


def flag(field: str) -> str:
    """The command-line spelling of a config field: ``noise_sigma`` -> ``--noise-sigma``."""
    return "--" + field.replace("_", "-")


def check_int(name: str, value: Any, low: int | None = None, high: int | None = None) -> int:
    """An int (not a bool) in ``[low, high]`` (either bound may be open-ended)."""
    if isinstance(value, bool) or not isinstance(value, int):
        raise ConfigError(f"{name} must be an int, got {value!r} ({type(value).__name__})")
    if (low is not None and value < low) or (high is not None and value > high):
        raise ConfigError(f"{name} must be {_bounds(low, high, False, False)}, got {value}")
    return value


def check_number(name: str, value: Any, low: float | None = None, high: float | None = None,
                 *, low_open: bool = False, high_open: bool = False) -> float:
    """A finite number (not a bool) within the bounds, as a float; ``low_open`` excludes
    ``low`` itself (``> low``), ``high_open`` excludes ``high``."""
    if isinstance(value, bool) or not isinstance(value, (int, float)):
        raise ConfigError(f"{name} must be a number, got {value!r} ({type(value).__name__})")
    v = float(value)
    if not math.isfinite(v):
        raise ConfigError(f"{name} must be finite, got {value}")
    if ((low is not None and (v <= low if low_open else v < low))
            or (high is not None and (v >= high if high_open else v > high))):
        raise ConfigError(f"{name} must be {_bounds(low, high, low_open, high_open)}, "
                          f"got {value}")
    return v


def check_bool(name: str, value: Any) -> bool:
    if not isinstance(value, bool):
        raise ConfigError(f"{name} must be a bool, got {value!r}")
    return value


def check_choice(name: str, value: Any, allowed: Sequence[Any]) -> Any:
    if value not in allowed:
        raise ConfigError(f"{name} must be one of {tuple(allowed)}, got {value!r}")
    return value


def check_names(where: str, given: Sequence[str], allowed: Sequence[str]) -> None:
    """Every name in ``given`` is one of ``allowed``; else an error listing both."""
    unknown = sorted(set(given) - set(allowed))
    if unknown:
        raise ConfigError(f"unknown {where} {unknown}; allowed: {list(allowed)}")


def check_name_list(name: str, value: Any, allowed: Sequence[str],
                    allow_empty: bool = True) -> tuple[str, ...]:
    """A list (or tuple) of distinct names from ``allowed``, as a tuple in the given order."""
    if isinstance(value, str) or not isinstance(value, (tuple, list)) or (
            not value and not allow_empty):
        raise ConfigError(f"{name} must be a {'' if allow_empty else 'non-empty '}list of "
                          f"names from {','.join(allowed)}, got {value!r}")
    unknown = [v for v in value if v not in allowed]
    if unknown:
        raise ConfigError(f"{name}: unknown name(s) {', '.join(map(str, unknown))}; allowed: "
                          f"{','.join(allowed)}")
    duplicated = sorted({v for v in value if list(value).count(v) > 1})
    if duplicated:
        raise ConfigError(f"{name}: duplicate name(s) {', '.join(duplicated)}; each may "
                          f"appear once")
    return tuple(value)


def _bounds(low: float | None, high: float | None, low_open: bool, high_open: bool) -> str:
    if high is None:
        return f"{'>' if low_open else '>='} {low}"
    if low is None:
        return f"{'<' if high_open else '<='} {high}"
    return f"in {'(' if low_open else '['}{low}, {high}{')' if high_open else ']'}"
