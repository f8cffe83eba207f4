"""Base of every algorithm's typed config (DESIGN §6 common defaults, paper Table 2)."""

from __future__ import annotations

from dataclasses import dataclass, fields

from ...validate import ConfigError, check_int, check_number, flag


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
        check_number(flag("gamma"), self.gamma, 0.0, 1.0)
        check_int(flag("batch_size"), self.batch_size, 1)
        if not self.hidden or any(not isinstance(h, int) or h < 1 for h in self.hidden):
            raise ConfigError(f"--hidden must be a non-empty tuple of positive ints, "
                              f"got {self.hidden!r}")

    @classmethod
    def field_names(cls) -> tuple[str, ...]:
        return tuple(f.name for f in fields(cls))
