"""The arena of a scenario assembled with ``mujoco.MjSpec`` from the pieces in ``assets/``.

Like dm_control, the geometry, colours and actuators live in the MJCF files; this module only
places pieces and names them: ``pursuer_<i>/agent``, ``evader_<e>/agent``,
``static_<s>/box``, ``dynamic_<d>/block``, ``floor``, ``wall_*``, cameras ``top`` and
``perspective`` (DESIGN §5). Each agent's slide joints have ``ref`` = its initial cell, so a
joint's ``qpos`` is the body's world coordinate and a position target is a cell centre. With
``body="diffdrive"`` each agent is a wheeled robot on a free joint instead
(``assets/diffdrive_*.xml``): its chassis xy is the free joint's first two coordinates.
"""

from __future__ import annotations

from dataclasses import dataclass
from importlib import resources
from pathlib import Path

import mujoco
import numpy as np

from ..config import Scenario
from .config import PhysicsConfig
from .framing import arena_corners, fit_perspective, quat_of, south_view, top_extent


def shipped_asset_dir() -> Path:
    """The folder of MJCF pieces that belongs to this copy of ``pe_mujoco``.

    The pieces are the resources of the package ``pe_mujoco.assets``, which the build maps to
    the top-level ``assets/`` folder: a wheel holds them in ``pe_mujoco/assets/``, an editable
    install points the name at the checkout's ``assets/``. Imported from a source tree that is
    not installed, that package is missing, or it is another checkout's editable install; the
    ``assets/`` beside this package is then the one that goes with the code.
    """
    package = Path(__file__).resolve().parents[1]
    checkout = package.parent / "assets"
    try:
        found = resources.files("pe_mujoco.assets")
    except ModuleNotFoundError:
        return checkout
    # Only a folder on disk will do: MuJoCo reads the pieces, and the includes, by file name.
    if isinstance(found, Path) and found.resolve() in (package / "assets", checkout):
        return found.resolve()
    return checkout


ASSET_DIR = shipped_asset_dir()
PIECES = ("arena", "materials", "pursuer", "evader", "diffdrive_pursuer", "diffdrive_evader",
          "static_obstacle", "dynamic_obstacle")
# The piece of each agent kind, per body (PhysicsConfig.body).
AGENT_PIECES = {"holonomic": {"pursuer": "pursuer", "evader": "evader"},
                "diffdrive": {"pursuer": "diffdrive_pursuer", "evader": "diffdrive_evader"}}
_AGENT = {"body": ("agent",), "joint": ("x", "y"), "geom": ("collider", "visual"),
          "actuator": ("x", "y")}
_ROBOT = {"body": ("agent", "wheel_left", "wheel_right"),
          "joint": ("root", "wheel_left", "wheel_right"),
          "geom": ("collider", "visual", "nose", "tyre_left", "tyre_right"),
          "actuator": ("wheel_left", "wheel_right")}
# Contact bits: agent colliders, walls and obstacles share bit 1; a robot's tyres and skids
# touch only the floor, on bit 2 (the floor has no contacts with holonomic bodies).
AGENT_BIT, FLOOR_BIT = 1, 2
# Coordinates of one agent in qpos: two slides, or a free joint (7) and two wheel hinges.
QPOS_PER_AGENT = {"holonomic": 2, "diffdrive": 9}
# What the Python side refers to by name in each piece (materials.xml is checked through
# the arena that includes it).
REQUIRED_NAMES: dict[str, dict[str, tuple[str, ...]]] = {
    "arena": {"geom": ("floor", "wall_north", "wall_south", "wall_east", "wall_west"),
              "camera": ("top", "perspective"),
              "material": ("floor", "floor_plain", "grid_line", "wall", "pursuer", "evader",
                           "static_obstacle", "dynamic_obstacle", "wheel", "heading")},
    "pursuer": _AGENT,
    "evader": _AGENT,
    "diffdrive_pursuer": _ROBOT,
    "diffdrive_evader": _ROBOT,
    "static_obstacle": {"geom": ("box",)},
    "dynamic_obstacle": {"body": ("block",), "geom": ("box",)},
}


class AssetError(ValueError):
    """A missing or malformed MJCF asset; the message names the file."""


def asset_path(piece: str, asset_dir: Path | str | None = None) -> Path:
    """Path of ``assets/<piece>.xml`` (an error naming it when it does not exist)."""
    path = Path(asset_dir or ASSET_DIR) / f"{piece}.xml"
    if not path.is_file():
        raise AssetError(f"MJCF asset {path} is missing (the {piece!r} piece of the arena; "
                         f"expected pieces {list(PIECES)} in {path.parent})")
    return path


def load_piece(piece: str, asset_dir: Path | str | None = None) -> mujoco.MjSpec:
    """Parse one piece file into an ``MjSpec``; a parse error names the file."""
    path = asset_path(piece, asset_dir)
    if piece == "arena":  # the arena includes materials.xml; check it before MuJoCo does
        asset_path("materials", asset_dir)
    try:
        spec = mujoco.MjSpec.from_file(str(path))
    except Exception as err:
        raise AssetError(f"MJCF asset {path} is malformed: {err}") from err
    missing = [f"{kind} {name!r}" for kind, names in REQUIRED_NAMES[piece].items()
               for name in names if getattr(spec, kind)(name) is None]
    if missing:
        raise AssetError(f"MJCF asset {path} lacks the named element(s) "
                         f"{', '.join(missing)} that the arena refers to")
    return spec


@dataclass(frozen=True)
class Layout:
    """Cells of every body at build time (the joints' ``ref``, the obstacles' places)."""

    pursuers: np.ndarray  # (P, 2)
    evaders: np.ndarray  # (E, 2)
    obstacles: np.ndarray  # (S, 2)
    dynamic_obstacles: np.ndarray  # (D, 2)

    @staticmethod
    def row_major(sc: Scenario) -> Layout:
        """Distinct cells in row-major order: a valid layout before any reset."""
        counts = (sc.n_pursuers, sc.n_evaders, sc.n_static_obstacles, sc.n_dynamic_obstacles)
        flat = np.arange(sum(counts))
        cells = np.stack([flat % sc.width, flat // sc.width], axis=1).astype(np.int64)
        parts = np.split(cells, np.cumsum(counts)[:-1])
        return Layout(*parts)


def _attach(spec: mujoco.MjSpec, piece: mujoco.MjSpec, prefix: str, pos) -> None:
    frame = spec.worldbody.add_frame(pos=[float(pos[0]), float(pos[1]), 0.0])
    spec.attach(piece, prefix=prefix, frame=frame)


def _share_materials(spec: mujoco.MjSpec) -> None:
    # attach() prefixes material references; every piece uses the arena's materials.xml.
    for geom in spec.geoms:
        if "/" in geom.material:
            geom.material = geom.material.rsplit("/", 1)[1]


def _size_world(spec: mujoco.MjSpec, sc: Scenario) -> None:
    W, H = sc.width, sc.height
    cx, cy = (W - 1) / 2, (H - 1) / 2
    floor = spec.geom("floor")
    floor.pos = [cx, cy, 0.0]
    floor.size = [W / 2 + 1, H / 2 + 1, 1.0]
    # builtin checker: 2 squares per repeat, so one square per cell, edges on cell borders.
    spec.material("floor").texrepeat = [(W + 2) / 2, (H + 2) / 2]
    t = spec.geom("wall_north").size[1]
    half_x, half_y = W / 2 + 2 * t, H / 2 + 2 * t
    for name, pos, size in (("wall_north", (cx, H - 0.5 + t), (half_x, t)),
                            ("wall_south", (cx, -0.5 - t), (half_x, t)),
                            ("wall_east", (W - 0.5 + t, cy), (t, half_y)),
                            ("wall_west", (-0.5 - t, cy), (t, half_y))):
        wall = spec.geom(name)
        wall.pos = [pos[0], pos[1], wall.size[2]]
        wall.size = [size[0], size[1], wall.size[2]]
    # Both cameras show the whole arena with a margin (framing.py), fitted for a square
    # frame; the renderer refits the field for frames of other shapes.
    corners = arena_corners(W, H, t, 2 * spec.geom("wall_north").size[2])
    top = spec.camera("top")
    top.fovy = top_extent(corners, 1.0)
    top.pos = [cx, cy, 2.0 * max(W, H)]
    top.quat = [1.0, 0.0, 0.0, 0.0]
    persp = spec.camera("perspective")
    axes = south_view()
    persp.pos = fit_perspective(corners, axes, persp.fovy, 1.0)
    persp.quat = quat_of(axes)
    for camera in (top, persp):  # the asset's xyaxes would otherwise win over the quat
        camera.alt.type = mujoco.mjtOrientation.mjORIENTATION_QUAT


def build_arena(sc: Scenario, cfg: PhysicsConfig, layout: Layout | None = None,
                asset_dir: Path | str | None = None) -> mujoco.MjSpec:
    """The arena spec of scenario ``sc`` with every DESIGN §5 constant of ``cfg`` applied."""
    layout = layout or Layout.row_major(sc)
    spec = load_piece("arena", asset_dir)
    spec.copy_during_attach = True  # each piece file is attached once per body
    spec.option.timestep = cfg.timestep
    spec.option.integrator = mujoco.mjtIntegrator.mjINT_IMPLICITFAST
    _size_world(spec, sc)
    agents = AGENT_PIECES[cfg.body]
    pieces = {name: load_piece(agents.get(name, name), asset_dir)
              for name in ("pursuer", "evader", "static_obstacle", "dynamic_obstacle")}
    for kind, cells in (("pursuer", layout.pursuers), ("evader", layout.evaders)):
        for i, cell in enumerate(cells):
            _attach(spec, pieces[kind], f"{kind}_{i}/", cell)
    for i, cell in enumerate(layout.obstacles):
        _attach(spec, pieces["static_obstacle"], f"static_{i}/", cell)
    for i, cell in enumerate(layout.dynamic_obstacles):
        _attach(spec, pieces["dynamic_obstacle"], f"dynamic_{i}/", cell)
    _share_materials(spec)
    robots = cfg.body == "diffdrive"
    if cfg.walls_collide or robots:  # a robot on a free joint has no joint limits
        for side in ("north", "south", "east", "west"):
            wall = spec.geom(f"wall_{side}")
            wall.contype = wall.conaffinity = AGENT_BIT
    for geom in spec.geoms:
        if (geom.contype | geom.conaffinity) & AGENT_BIT:
            geom.solref = list(cfg.solref)
            geom.margin = cfg.contact_margin / 2  # MuJoCo adds the margins of a pair
    if cfg.agent_friction or cfg.wall_friction:
        _frictional_contacts(spec, cfg)
    if robots:
        _place_robots(spec, sc, cfg, layout)
        return spec
    for kind, cells, speed in (("pursuer", layout.pursuers, 1),
                               ("evader", layout.evaders, sc.evader_speed)):
        for i, cell in enumerate(cells):
            prefix = f"{kind}_{i}/"
            body = spec.body(prefix + "agent")
            spec.geom(prefix + "collider").size = [cfg.collider_radius, 0.0, 0.0]
            kp, kv = cfg.gains(body.mass, speed)
            for axis, value, cells in zip("xy", cell, (sc.width, sc.height), strict=True):
                joint = spec.joint(prefix + axis)
                joint.ref = float(value)
                # The walls: faces at -0.5 and cells - 0.5, the collider's radius away.
                if not cfg.walls_collide:
                    joint.range = [-0.5 + cfg.collider_radius,
                                   cells - 0.5 - cfg.collider_radius]
                    joint.limited = mujoco.mjtLimited.mjLIMITED_TRUE
                    joint.solref_limit = list(cfg.solref)
                act = spec.actuator(prefix + axis)
                act.gainprm[0] = kp
                act.biasprm[:3] = [0.0, -kp, -kv]
    return spec


def _frictional_contacts(spec: mujoco.MjSpec, cfg: PhysicsConfig) -> None:
    """Sliding friction (condim 3) where the config asks for it (DESIGN §5.1).

    Walls and obstacles get priority 1, so a body-wall contact takes the wall's condim and
    friction and a body-body contact the bodies'; the coefficients are drawn per episode.
    """
    for geom in spec.geoms:
        if not (geom.contype | geom.conaffinity) & AGENT_BIT:  # not a robot's tyres
            continue
        if geom.name.endswith("/collider"):
            geom.condim = 3 if cfg.agent_friction else 1
        else:
            geom.priority = 1
            geom.condim = 3 if cfg.wall_friction else 1


def _place_robots(spec: mujoco.MjSpec, sc: Scenario, cfg: PhysicsConfig,
                  layout: Layout) -> None:
    """Robots stand on the floor (gravity on) and touch it with their tyres and skids only;
    the free joints start on the layout's cells, facing +x."""
    floor = spec.geom("floor")
    floor.contype, floor.conaffinity = FLOOR_BIT, 0
    # Tyre friction in elliptic cones: three rows per contact instead of the pyramid's four,
    # so a step costs less (`pe-mujoco bench physics` measures it).
    spec.option.cone = mujoco.mjtCone.mjCONE_ELLIPTIC
    for kind, cells in (("pursuer", layout.pursuers), ("evader", layout.evaders)):
        for i in range(len(cells)):
            spec.geom(f"{kind}_{i}/collider").size = [cfg.collider_radius, 0.0, 0.0]


def compile_arena(spec: mujoco.MjSpec) -> mujoco.MjModel:
    try:
        return spec.compile()
    except Exception as err:
        raise AssetError(f"the arena assembled from {ASSET_DIR} does not compile: {err}"
                         ) from err


@dataclass(frozen=True)
class ArenaIndex:
    """Where each named thing sits in the compiled model's arrays."""

    n_agents: int
    evader_geoms: np.ndarray  # (E, k) geom ids of each evader (all of its bodies' geoms)
    static_geoms: np.ndarray  # (S,)
    dynamic_mocap: np.ndarray  # (D,)
    agent_bodies: np.ndarray  # (N,) body ids (a robot's chassis), pursuers then evaders
    colliders: np.ndarray  # (N,) collider geom ids
    world_colliders: np.ndarray  # geoms that collide with agents and do not belong to one
    body: str = "holonomic"  # PhysicsConfig.body of the arena
    names: tuple[str, ...] = ()  # pursuer_<i>, then evader_<e>

    @property
    def qpos_per_agent(self) -> int:
        return QPOS_PER_AGENT[self.body]

    @staticmethod
    def of(model: mujoco.MjModel, sc: Scenario, body: str = "holonomic") -> ArenaIndex:
        names = ([f"pursuer_{i}" for i in range(sc.n_pursuers)]
                 + [f"evader_{e}" for e in range(sc.n_evaders)])
        # The backend reads qpos/ctrl as (N, 2) views (strided over a robot's free joint and
        # wheels): check the attach order gave that.
        stride = QPOS_PER_AGENT[body]
        holonomic = body == "holonomic"
        for n, name in enumerate(names):
            joints = ((f"{name}/x", 2 * n), (f"{name}/y", 2 * n + 1)) if holonomic else \
                ((f"{name}/root", stride * n),)
            acts = ("x", "y") if holonomic else ("wheel_left", "wheel_right")
            for joint, qposadr in joints:
                if model.joint(joint).qposadr[0] != qposadr:
                    raise AssetError(f"{joint}: agent joints must come first, {stride} "
                                     f"coordinates per agent, in {ASSET_DIR}")
            for k, act in enumerate(acts):
                if model.actuator(f"{name}/{act}").id != 2 * n + k:
                    raise AssetError(f"{name}/{act}: agent actuators must come first, two "
                                     f"per agent, in {ASSET_DIR}")
        # Every geom of an agent's bodies: a robot's wheels are bodies of their own.
        root_of = model.body_rootid[model.geom_bodyid]
        evader_geoms = np.array([np.flatnonzero(root_of == model.body(f"evader_{e}/agent").id)
                                 for e in range(sc.n_evaders)], dtype=np.int64)
        static = np.array([model.geom(f"static_{s}/box").id
                           for s in range(sc.n_static_obstacles)], dtype=np.int64)
        mocap = np.array([model.body(f"dynamic_{d}/block").mocapid[0]
                          for d in range(sc.n_dynamic_obstacles)], dtype=np.int64)
        bodies = np.array([model.body(f"{name}/agent").id for name in names], np.int64)
        colliders = np.array([model.geom(f"{name}/collider").id for name in names], np.int64)
        colliding = ((model.geom_contype | model.geom_conaffinity) & AGENT_BIT) != 0
        world = np.flatnonzero(colliding & ~np.isin(root_of, bodies))
        return ArenaIndex(len(names), evader_geoms, static, mocap, bodies, colliders,
                          world.astype(np.int64), body, tuple(names))
