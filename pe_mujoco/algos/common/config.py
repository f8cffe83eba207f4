"""Base of every algorithm's typed config (DESIGN §6 common defaults, paper Table 2)."""

from __future__ import annotations

from dataclasses import dataclass, fields

from ...config import ConfigError


@dataclass(frozen=True)
class AlgoConfig:
    """Hyperparameters shared by all four algorithms; each algorithm subclasses it."""

    gamma: float = 0.95
    """Discount factor (paper §5.1)."""
    batch_size: int = 128
    """Minibatch size of every gradient step (paper §5.1)."""
    hidden: tuple[int, ...] = (128, 128)
    """Hidden layer widths of every MLP (Table 2: 2x128)."""

    def __post_init__(self) -> None:
        check_range(self, "gamma", 0.0, 1.0)
        check_positive_int(self, "batch_size")
        if not self.hidden or any(not isinstance(h, int) or h < 1 for h in self.hidden):
            raise ConfigError(f"--hidden must be a non-empty tuple of positive ints, "
                              f"got {self.hidden!r}")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))


def _flag(name: str) -> str:
    return "--" + name.replace("_", "-")


def check_range(cfg: object, name: str, low: float, high: float, *, low_open: bool = False
                ) -> None:
    """``low <= value <= high`` (``low < value`` with ``low_open``), naming the CLI flag."""
    v = getattr(cfg, name)
    if isinstance(v, bool) or not isinstance(v, (int, float)) or v != v:
        raise ConfigError(f"{_flag(name)} must be a number, got {v!r}")
    if (v <= low if low_open else v < low) or v > high:
        lo = "(" if low_open else "["
        raise ConfigError(f"{_flag(name)} must be in {lo}{low}, {high}], got {v}")


def check_positive(cfg: object, name: str) -> None:
    check_range(cfg, name, 0.0, float("inf"), low_open=True)


def check_positive_int(cfg: object, name: str, minimum: int = 1) -> None:
    v = getattr(cfg, name)
    if isinstance(v, bool) or not isinstance(v, int) or v < minimum:
        raise ConfigError(f"{_flag(name)} must be an int >= {minimum}, got {v!r}")
