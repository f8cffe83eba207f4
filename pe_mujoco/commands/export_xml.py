"""``pe-mujoco export-xml``: a scenario's arena as one self-contained MJCF file.

The arena is assembled exactly as the ``mujoco`` backend assembles it (DESIGN §5), with the
bodies on the cells of the episode that ``--seed`` starts, so ``python -m mujoco.viewer
--mjcf=arena.xml`` shows that first state. In the file a position actuator's ``ctrl`` is the
offset from the agent's start cell (the backend's ``ctrl`` is the target cell itself), so
with ``ctrl = 0`` every agent rests on its cell. With ``--backend-option body=diffdrive``
the agents are wheeled robots, whose ``ctrl`` are wheel speeds: at 0 they brake where they
stand. The file is reloaded with ``mujoco.MjModel.from_xml_path`` before it replaces
``--out``.
"""

from __future__ import annotations

import argparse
from pathlib import Path

import mujoco

from ..config import make_scenario
from ..files import atomic_path
from ..grid.game import GridGame
from ..physics.arena import Layout, build_arena
from ..physics.config import PhysicsConfig
from .arguments import parse_backend_options, parse_set_overrides


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("--scenario", default="paper", help="scenario preset (default paper)")
    parser.add_argument("--set", action="append", metavar="FIELD=VALUE",
                        help="override a scenario field (repeatable)")
    parser.add_argument("--backend-option", action="append", metavar="KEY=VALUE",
                        help="physics option, e.g. substeps=20 (repeatable)")
    parser.add_argument("--seed", type=int, default=0,
                        help="place bodies as reset(seed) does (default 0)")
    parser.add_argument("--out", required=True, help="output .xml path")


def export_arena(scenario, config: PhysicsConfig, seed: int) -> str:
    """MJCF text of the arena with the bodies of ``reset(seed)``'s first state."""
    game = GridGame(scenario, 1)
    game.reset(seeds=[seed])
    layout = Layout(game.pursuers[0], game.evaders[0], game.static_obstacles[0],
                    game.dynamic_obstacles[0])
    spec = build_arena(scenario, config, layout)
    for act in spec.actuators:
        # Opened in the viewer, ctrl starts at 0: a bias of kp * ref makes ctrl the offset
        # from the start cell, so the arena rests instead of pulling everyone to (0, 0).
        act.biasprm[0] = -act.biasprm[1] * spec.joint(act.target).ref
    spec.add_key(name="start", qpos=spec.compile().qpos0.tolist())
    spec.compile()
    return spec.to_xml()


def run(args: argparse.Namespace) -> int:
    out = Path(args.out)
    if out.suffix.lower() != ".xml":
        raise ValueError(f"--out must end in .xml, got {args.out!r}")
    if not out.parent.is_dir():
        raise FileNotFoundError(f"--out {args.out!r}: directory {str(out.parent)!r} does not "
                                f"exist")
    if args.seed < 0:
        raise ValueError(f"--seed must be >= 0, got {args.seed}")
    scenario = make_scenario(args.scenario, **parse_set_overrides(args.set))
    config = PhysicsConfig.from_options(**parse_backend_options(args.backend_option))
    text = export_arena(scenario, config, args.seed)
    with atomic_path(out) as tmp:
        tmp.write_text(text, encoding="utf-8")
        model = mujoco.MjModel.from_xml_path(str(tmp))  # only a file MuJoCo loads is kept
    print(f"wrote {out} ({model.nbody} bodies, {model.ngeom} geoms, {model.nu} actuators); "
          f"view it with: python -m mujoco.viewer --mjcf={out}")
    return 0
