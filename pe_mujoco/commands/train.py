"""``pe-mujoco train``: train mhddpg, ddpg, ppo or dqn (DESIGN §6) into a run directory.

Every field of ``RunConfig`` and of each algorithm's config dataclass is a flag
(``noise_sigma`` -> ``--noise-sigma``), generated from the dataclasses, so the defaults are
DESIGN §6 / Table 2 and a new hyperparameter is a new flag without further code. Settings
are taken, later winning: dataclass defaults, ``--config FILE`` (TOML or JSON, e.g. the
presets in ``train/``), the flags given. With ``--resume`` the run directory's own
``config.json`` replaces the defaults, so ``pe-mujoco train --out runs/X --resume`` continues
a killed run unchanged. A file written for another algorithm than ``--algo`` lends it the
``[hyperparameters]`` they share (``actor_lr`` from mhddpg to ppo) and stops on any other, so
no setting of the file is silently dropped.
"""

from __future__ import annotations

import argparse
import dataclasses
import importlib
import json
import sys
import tomllib
import typing
from pathlib import Path
from typing import Any

from ..validate import ConfigError, flag
from .arguments import add_examples

# Flags with their own spelling below.
RUN_ONLY = ("algo", "scenario_overrides", "curriculum", "backend_options")


def _algo_configs() -> dict[str, type]:
    """Config classes of the algorithms whose modules exist (ppo/dqn may not yet)."""
    from ..algos import ALGORITHMS

    out = {}
    for name, (module, _, cfg_name) in ALGORITHMS.items():
        try:
            out[name] = getattr(importlib.import_module(module), cfg_name)
        except ModuleNotFoundError as err:
            if err.name != module:
                raise
    return out


def _tuple_of_ints(text: str) -> tuple[int, ...]:
    try:
        values = tuple(int(v) for v in text.replace(" ", "").split(",") if v)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected comma-separated ints such as 128,128, "
                                         f"got {text!r}") from None
    return values


def _tuple_of_names(text: str) -> tuple[str, ...]:
    """Comma-separated names as given (the config checks them, naming its flag)."""
    return tuple(v.strip() for v in text.split(",") if v.strip())


def _argument(parser: Any, name: str, hint: Any, help_text: str) -> None:
    kwargs: dict[str, Any] = {"default": None, "dest": name, "help": help_text}
    if hint is bool:
        kwargs["action"] = argparse.BooleanOptionalAction
    elif hint in (int, float, str):
        kwargs.update(type=hint, metavar=hint.__name__.upper())
    elif typing.get_origin(hint) is tuple and typing.get_args(hint)[0] is str:
        kwargs.update(type=_tuple_of_names, metavar="A,B")
    elif typing.get_origin(hint) is tuple:
        kwargs.update(type=_tuple_of_ints, metavar="N,N")
    else:
        return
    parser.add_argument(flag(name), **kwargs)


def _field_help(cls: type) -> dict[str, str]:
    """Attribute docstrings of a dataclass (the string literal after each field)."""
    import ast
    import inspect

    tree = ast.parse(inspect.getsource(cls))
    body = tree.body[0].body  # type: ignore[attr-defined]
    out = {}
    for node, nxt in zip(body, body[1:], strict=False):
        if (isinstance(node, ast.AnnAssign) and isinstance(node.target, ast.Name)
                and isinstance(nxt, ast.Expr) and isinstance(nxt.value, ast.Constant)):
            out[node.target.id] = " ".join(str(nxt.value.value).split())
    return out


def _all_help(cls: type) -> dict[str, str]:
    out: dict[str, str] = {}
    for base in reversed(cls.__mro__):
        if dataclasses.is_dataclass(base):
            out.update(_field_help(base))
    return out


def add_arguments(parser: argparse.ArgumentParser) -> None:
    from ..algos import ALGORITHMS
    from ..algos.run_config import RunConfig

    add_examples(
        parser,
        "pe-mujoco train --algo mhddpg --scenario paper --seed 0 --episodes 1000 "
        "--out runs/mhddpg-s0",
        "pe-mujoco train --config train/quick.toml --out runs/quick",
        "pe-mujoco train --backend mujoco --backend-option conflicts=physics "
        "--backend-option physics_profile=realistic --out runs/mhddpg-arena",
        "pe-mujoco train --out runs/mhddpg-s0 --resume")
    parser.add_argument("--out", required=True, metavar="DIR", help="run directory to write")
    parser.add_argument("--resume", action="store_true",
                        help="continue the run in --out from its checkpoint.pt")
    parser.add_argument("--config", metavar="FILE", default=None,
                        help="TOML/JSON settings file (e.g. train/paper.toml); flags win")
    parser.add_argument("--algo", default=None, choices=sorted(ALGORITHMS),
                        help="algorithm (default: mhddpg)")
    parser.add_argument("--set", action="append", metavar="FIELD=VALUE", dest="overrides",
                        help="override a scenario field, e.g. --set n_pursuers=15 (repeatable)")
    run_group = parser.add_argument_group("run settings")
    hints = typing.get_type_hints(RunConfig)
    helps = _all_help(RunConfig)
    for f in dataclasses.fields(RunConfig):
        if f.name == "curriculum":  # a table of scenario fields, given like --set
            run_group.add_argument("--curriculum", action="append", metavar="FIELD=VALUE",
                                   dest="curriculum_items",
                                   help=f"{helps['curriculum']} (default: none)")
        elif f.name == "backend_options":  # a table of the backend's options
            run_group.add_argument("--backend-option", action="append", metavar="NAME=VALUE",
                                   dest="backend_items",
                                   help=f"{helps['backend_options']} (default: none)")
        elif f.name not in RUN_ONLY:
            default = f.default if f.default is not dataclasses.MISSING else None
            _argument(run_group, f.name, hints[f.name], f"{helps.get(f.name, '')} "
                                                        f"(default: {default})")
    owners: dict[str, list[str]] = {}
    info: dict[str, tuple[Any, str, list[str]]] = {}
    for algo, cls in _algo_configs().items():
        algo_hints, algo_help = typing.get_type_hints(cls), _all_help(cls)
        for f in dataclasses.fields(cls):
            if f.name in hints:
                continue
            owners.setdefault(f.name, []).append(algo)
            entry = info.setdefault(f.name, (algo_hints[f.name], algo_help.get(f.name, ""), []))
            entry[2].append(f"{algo}: {f.default}")
    group = parser.add_argument_group("algorithm hyperparameters (defaults: DESIGN §6)")
    for name, (hint, text, defaults) in info.items():
        _argument(group, name, hint, f"{text} (default {'; '.join(defaults)})")
    parser.set_defaults(_hyper_owners=owners)


def _read_file(path: str) -> dict[str, Any]:
    p = Path(path)
    if not p.is_file():
        raise FileNotFoundError(f"--config {path!r} does not exist")
    try:
        text = p.read_text()
        data = json.loads(text) if p.suffix == ".json" else tomllib.loads(text)
    except (json.JSONDecodeError, tomllib.TOMLDecodeError) as err:
        raise ConfigError(f"--config {path!r} is not valid {p.suffix[1:] or 'TOML'}: "
                          f"{err}") from None
    if not isinstance(data, dict):
        raise ConfigError(f"--config {path!r} must hold a table of settings")
    return data


def resolve_configs(args: argparse.Namespace) -> tuple[Any, Any]:
    """(RunConfig, algorithm config) from defaults, the run's config.json on --resume, the
    --config file and the flags, in that order."""
    from ..algos.run_config import RunConfig, config_from_dict
    from ..algos.trainer import resolve_algorithm
    from .arguments import parse_backend_options, parse_set_overrides

    run_values: dict[str, Any] = {}
    # Hyperparameter sets with the algorithm they were written for (None: the chosen one).
    sources: list[tuple[str | None, dict[str, Any], str | None]] = []
    saved = Path(args.out) / "config.json"
    if args.resume and saved.is_file():
        data = json.loads(saved.read_text())
        run_values.update(data.get("run", {}))
        sources.append((run_values.get("algo"), data.get("algo_config", {}), None))
    if args.config:
        data = dict(_read_file(args.config))
        file_hyper = data.pop("hyperparameters", {})
        if not isinstance(file_hyper, dict):
            raise ConfigError(f"--config {args.config!r}: [hyperparameters] must be a table")
        run_values.update(_backend_table(data, f"--config {args.config!r}"))
        sources.append((data.get("algo"), file_hyper, f"--config {args.config!r}"))
    given = {k: v for k, v in vars(args).items() if v is not None}
    run_fields = {f.name for f in dataclasses.fields(RunConfig)}
    for name in run_fields - {"scenario_overrides", "curriculum", "backend_options"}:
        if name in given:
            run_values[name] = given[name]
    if getattr(args, "backend_items", None):
        run_values["backend_options"] = {**run_values.get("backend_options", {}),
                                         **parse_backend_options(args.backend_items)}
    for key, items, option in (("scenario_overrides", args.overrides, "--set"),
                               ("curriculum", getattr(args, "curriculum_items", None),
                                "--curriculum")):
        if items:
            table = run_values.get(key, {})
            if not isinstance(table, dict):
                raise ConfigError(f"{option}: {key} of the settings file must be a table, got "
                                  f"{table!r}")
            run_values[key] = {**table, **parse_set_overrides(items, option)}
    algo = run_values.get("algo", "mhddpg")
    _, cfg_cls = resolve_algorithm(algo)
    cfg_fields = {f.name for f in dataclasses.fields(cfg_cls)}
    hyper: dict[str, Any] = {}
    for owner, values, where in sources:
        if owner not in (None, algo):
            if where is None:
                continue  # a resumed run of another algorithm: the trainer refuses it by name
            # A file for another algorithm lends the keys this one shares, and no others.
            foreign = sorted(set(values) - cfg_fields)
            if foreign:
                raise ConfigError(f"{where} trains {owner}; its [hyperparameters] "
                                  f"{', '.join(foreign)} are not hyperparameters of --algo "
                                  f"{algo}: remove them or use a file written for {algo}")
        hyper.update(values)
    for name, owners in getattr(args, "_hyper_owners", {}).items():
        if name in given:
            if name not in cfg_fields:
                raise ConfigError(f"{flag(name)} is not a hyperparameter of --algo {algo} "
                                  f"(it belongs to {', '.join(owners)})")
            hyper[name] = given[name]
    run = config_from_dict(RunConfig, run_values, f"--config {args.config}"
                           if args.config else "run settings")
    cfg = config_from_dict(cfg_cls, hyper, f"--algo {algo} hyperparameters")
    return run, cfg


def _backend_table(data: dict[str, Any], where: str) -> dict[str, Any]:
    """Settings with a ``[backend]`` table (its ``name``, the backend, and its options)
    turned into the ``backend`` and ``backend_options`` fields."""
    table = data.get("backend")
    if not isinstance(table, dict):
        return data
    out = {k: v for k, v in data.items() if k != "backend"}
    options = dict(table)
    if "name" in options:
        out["backend"] = options.pop("name")
    if "backend_options" in out:
        raise ConfigError(f"{where}: give the backend's options either in [backend] or as "
                          f"backend_options, not both")
    out["backend_options"] = options
    return out


def backend_text(backend: str, options: dict[str, Any]) -> str:
    """A backend and its options as one phrase: ``mujoco (conflicts=physics, ...)``."""
    if not options:
        return backend
    return f"{backend} ({', '.join(f'{k}={v}' for k, v in options.items())})"


def _aids_text(run_cfg: Any) -> str:
    """The learning aids of a run as the start line names them ('' when none is on)."""
    aids = []
    if run_cfg.init_from:
        aids.append(f"fine-tuning the networks of {run_cfg.init_from}")
    if run_cfg.curriculum:
        stage = run_cfg.curriculum_segments() * run_cfg.checkpoint_every
        aids.append(f"curriculum {run_cfg.curriculum} for the first {stage} episodes")
    if run_cfg.shaping:
        aids.append(f"{run_cfg.shaping_target} shaping c={run_cfg.shaping:g}")
    if run_cfg.penalty_warmup:
        aids.append(f"no invalid-move penalty for the first {run_cfg.penalty_warmup} episodes")
    return f", {', '.join(aids)}" if aids else ""


def run(args: argparse.Namespace) -> int:
    from ..algos.trainer import TrainingDivergedError, train

    run_cfg, algo_cfg = resolve_configs(args)
    sc = run_cfg.scenario_value()
    print(f"training {run_cfg.algo} on {run_cfg.scenario}"
          f"{' ' + str(run_cfg.scenario_overrides) if run_cfg.scenario_overrides else ''} "
          f"({sc.n_pursuers} pursuers, {sc.n_evaders} evaders, {sc.width}x{sc.height}), "
          f"backend {backend_text(run_cfg.backend, run_cfg.backend_options)}, "
          f"seed {run_cfg.seed}, {run_cfg.episodes} episodes"
          f"{_aids_text(run_cfg)} -> {args.out}", file=sys.stderr)
    try:
        result = train(run_cfg, algo_cfg, args.out, resume=args.resume)
    except TrainingDivergedError as err:
        print(f"pe-mujoco train: error: {err}", file=sys.stderr)
        return 3
    best = result.best_validation_success
    final = result.final_validation
    print(f"done: {result.episodes} episodes, {result.env_steps} env steps, {result.updates} "
          f"updates in {result.wall_time_s:.1f} s")
    if final:
        print(f"validation (seeds 20000+, {final['episodes']} episodes): final success "
              f"{100 * final['success_rate']:.1f}%, best {100 * (best or 0):.1f}%")
    print(f"run directory: {result.out_dir} (best.pt, final.pt, checkpoint.pt, episodes.csv, "
          f"eval.csv, tb/)")
    return 0
