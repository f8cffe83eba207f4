"""Argument parsing shared by the commands: ``--set FIELD=VALUE``, ``--backend-option``."""

from __future__ import annotations

import argparse
import ast
import dataclasses
from collections.abc import Callable
from typing import Any

from ..config import PRESETS, SCENARIO_FIELDS, ConfigError, Scenario, make_scenario

_FIELD_TYPES = {f.name: f.type for f in dataclasses.fields(Scenario)}


def add_examples(parser: argparse.ArgumentParser, *commands: str) -> None:
    """Show ``commands`` under "examples:" at the end of ``--help``, as written."""
    parser.formatter_class = argparse.RawDescriptionHelpFormatter
    parser.epilog = "examples:\n" + "\n".join(f"  {c}" for c in commands)


def add_episode_arguments(parser: argparse.ArgumentParser) -> None:
    """How evaluation episodes are played: ``--backend``, repeatable ``--backend-option``
    (``args.backend_options``), ``--seeds`` and ``--num-envs``."""
    from ..envs.backends import BACKENDS
    from ..evaluation.episodes import SEED_SETS

    parser.add_argument("--backend", default="grid", choices=list(BACKENDS),
                        help="game backend (default: grid)")
    parser.add_argument("--backend-option", action="append", metavar="KEY=VALUE",
                        dest="backend_options", help="an option of the backend (repeatable)")
    parser.add_argument("--seeds", default="evaluation", choices=list(SEED_SETS),
                        help="episode seeds: evaluation = 10000+i, validation = 20000+i "
                             "(default: evaluation)")
    parser.add_argument("--num-envs", type=positive_int, default=None, metavar="N",
                        help="games stepped together (default: 1000 on grid, 16 otherwise)")


def add_scenario_arguments(parser: argparse.ArgumentParser) -> None:
    """``--scenario PRESET`` (default paper) and repeatable ``--set FIELD=VALUE``
    (``args.overrides``)."""
    parser.add_argument("--scenario", default="paper", choices=sorted(PRESETS),
                        metavar="PRESET",
                        help=f"scenario preset, one of: {', '.join(sorted(PRESETS))} "
                             f"(default: paper)")
    parser.add_argument("--set", action="append", metavar="FIELD=VALUE", dest="overrides",
                        help="override a scenario field, e.g. --set n_pursuers=15 (repeatable)")


def int_at_least(low: int, why: str = "") -> Callable[[str], int]:
    """argparse type: an int >= ``low`` (argparse names the flag in its error; ``why``, if
    given, says in the message what the bound is for)."""
    reason = f" ({why})" if why else ""

    def parse(text: str) -> int:
        try:
            value = int(text)
        except ValueError:
            raise argparse.ArgumentTypeError(f"must be an int >= {low}, got {text!r}"
                                             ) from None
        if value < low:
            raise argparse.ArgumentTypeError(f"must be an int >= {low}{reason}, got {value}")
        return value

    return parse


positive_int = int_at_least(1)
non_negative_int = int_at_least(0)


def _parse_value(option: str, field: str, kind: str, text: str) -> Any:
    if kind == "bool":
        lowered = text.strip().lower()
        if lowered in ("1", "true", "yes", "on"):
            return True
        if lowered in ("0", "false", "no", "off"):
            return False
        raise ConfigError(f"{option} {field}={text}: {field} must be true or false")
    try:
        if kind == "int":
            return int(text)
        if kind == "float":
            return float(text)
    except ValueError:
        raise ConfigError(f"{option} {field}={text}: {field} must be "
                          f"{'an' if kind == 'int' else 'a'} {kind}") from None
    return text


def parse_set_overrides(items: list[str] | None, option: str = "--set") -> dict[str, Any]:
    """``--set FIELD=VALUE`` pairs -> scenario overrides, each value parsed as its field's type
    (``option`` is the flag the errors name, e.g. ``--curriculum``)."""
    out: dict[str, Any] = {}
    for item in items or ():
        field, sep, text = item.partition("=")
        field = field.strip()
        if not sep or not field:
            raise ConfigError(f"{option} expects FIELD=VALUE, got {item!r}")
        if field not in SCENARIO_FIELDS:
            raise ConfigError(f"{option} {field}: unknown scenario field; allowed: "
                              f"{list(SCENARIO_FIELDS)}")
        out[field] = _parse_value(option, field, _FIELD_TYPES[field], text)
    return out


# Words a flag value may spell a bool or None with, as --set reads its bool fields.
_WORDS = {"true": True, "yes": True, "on": True, "false": False, "no": False, "off": False,
          "none": None}


def parse_backend_options(items: list[str] | None) -> dict[str, Any]:
    """``--backend-option KEY=VALUE`` pairs; VALUE is true/false (yes/no, on/off) or none
    as --set reads them, else a Python literal, else a string."""
    out: dict[str, Any] = {}
    for item in items or ():
        key, sep, text = item.partition("=")
        if not sep or not key.strip():
            raise ConfigError(f"--backend-option expects KEY=VALUE, got {item!r}")
        if text.strip().lower() in _WORDS:
            out[key.strip()] = _WORDS[text.strip().lower()]
            continue
        try:
            out[key.strip()] = ast.literal_eval(text)
        except (ValueError, SyntaxError):
            out[key.strip()] = text
    return out


def add_per_policy_arguments(parser: argparse.ArgumentParser, policy_help: str) -> None:
    """POLICY... (help ``policy_help``), the scenario, ``--episodes`` (default 100), the
    episode options and ``--json``: the arguments of ``roles`` and ``evaders``."""
    parser.add_argument("policies", nargs="+", metavar="POLICY", help=policy_help)
    add_scenario_arguments(parser)
    parser.add_argument("--episodes", type=positive_int, default=100,
                        help="evaluation episodes per policy (default: 100)")
    add_episode_arguments(parser)
    parser.add_argument("--json", metavar="PATH", default=None,
                        help="also write the results as JSON to PATH ('-' = stdout, then the "
                             "table goes to stderr)")


def played_scenario(args: argparse.Namespace) -> tuple[dict[str, Any], dict[str, Any], Scenario]:
    """``(overrides, backend options, scenario)`` of a command that plays episodes: its
    ``--scenario``, ``--set`` and ``--backend-option`` (scenario fields there are refused)."""
    overrides = parse_set_overrides(args.overrides)
    options = parse_backend_options(args.backend_options)
    clash = sorted(set(options) & set(SCENARIO_FIELDS))
    if clash:
        raise ConfigError(f"--backend-option {clash}: scenario fields go through --set")
    return overrides, options, make_scenario(args.scenario, **overrides)


def load_policies(specs: list[str], scenario: Scenario, flag: str = "POLICY",
                  **kwargs: Any) -> list[Any]:
    """``make_policy`` of every spec (run directory, checkpoint or heuristic) for
    ``scenario``; a spec that cannot be loaded is an error naming ``flag`` and the spec."""
    from ..algos import make_policy

    policies = []
    for spec in specs:
        try:
            policies.append(make_policy(spec, scenario, **kwargs))
        except (ValueError, FileNotFoundError) as err:
            raise ValueError(f"{flag} {spec}: {err}") from err
    return policies
