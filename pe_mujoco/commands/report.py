"""``pe-mujoco report``: the command; the work is done in ``pe_mujoco.report.markdown``."""

from __future__ import annotations

import argparse
from pathlib import Path

from ..report.markdown import build_report, readme_block, update_readme
from ..validate import ConfigError


def add_arguments(parser: argparse.ArgumentParser) -> None:
    parser.add_argument("sweep_dir", metavar="SWEEP_DIR",
                        help="a sweep directory, or a report's data/ folder")
    parser.add_argument("--out", default=None, metavar="DIR",
                        help="report directory (default: docs/results); with --figure, "
                             "the PNG file to write")
    parser.add_argument("--readme", default=None, metavar="FILE",
                        help="also rewrite the results block of this markdown file")
    parser.add_argument("--link", default=None, metavar="PATH",
                        help="where the README's block links to (default: OUT/README.md)")
    parser.add_argument("--block", default=None, metavar="NAME",
                        help="name of the README block, between <!-- results:NAME:start --> "
                             "and <!-- results:NAME:end --> (default: the name of OUT)")
    parser.add_argument("--replays", action="store_true",
                        help="also write a replay page (pe-mujoco replay) per learner and "
                             "heuristic on the episode of Fig. 10, linked beside the figures "
                             "(needs a SWEEP_DIR with the runs' checkpoints)")
    drawn = parser.add_argument_group(
        "one figure on demand", "draw any figure of the results, kept in the report or "
        "not, into --out FILE.png (nothing else is written); --figure list prints every "
        "figure with the command that draws it")
    drawn.add_argument("--figure", default=None, metavar="KIND",
                       help="list, or one of: " + ", ".join(_kinds()))
    drawn.add_argument("--scenario", default=None, metavar="NAME",
                       help="the training scenario (default: the SPEC's first)")
    drawn.add_argument("--policy", default=None, metavar="ENTRY",
                       help="learning-curves, profile, role-situations, robustness: the "
                            "variant to draw beside the reference (default: the reference "
                            "and the algorithms); role-weights, weight-heatmap, "
                            "weights-vs-forces: the traced entry (default: the reference)")
    drawn.add_argument("--body", default=None, metavar="BODY",
                       help="robustness: the body (default: the SPEC's first)")


def _kinds() -> tuple[str, ...]:
    from ..report.catalogue import KINDS

    return KINDS


def run(args: argparse.Namespace) -> int:
    if args.figure is not None:
        return draw_figure(args)
    for flag in ("scenario", "policy", "body"):
        if getattr(args, flag) is not None:
            raise ConfigError(f"--{flag} only goes with --figure KIND")
    out = Path(args.out or "docs/results")
    summary = build_report(args.sweep_dir, out, replays=args.replays)
    print(f"wrote {out / 'README.md'}, {len(list((out / 'figures').glob('*.png')))} figures, "
          f"data/ ({sum(1 for p in (out / 'data').rglob('*') if p.is_file())} files)")
    if args.readme:
        name = args.block if args.block is not None else out.name
        link = args.link or (out / "README.md").as_posix()
        update_readme(Path(args.readme), readme_block(summary, link, name), name)
        print(f"updated the results block {name!r} of {args.readme}")
    return 0


def draw_figure(args: argparse.Namespace) -> int:
    """``--figure``: one figure of the results into ``--out``, or ``list``."""
    from ..report.catalogue import Catalogue
    from ..report.data import load_study

    catalogue = Catalogue(load_study(args.sweep_dir))
    if args.figure == "list":
        for f in catalogue.figures:
            print(f"{'kept ' if f.kept else '     '}{f.command(args.sweep_dir)}")
        return 0
    figure = catalogue.find(args.figure, args.scenario, args.policy, args.body)
    if args.out is None or not args.out.endswith(".png"):
        raise ConfigError(f"--out {args.out!r}: --figure writes one PNG file; give "
                          f"--out FILE.png (e.g. --out {figure.file})")
    if not catalogue.draw(figure, Path(args.out)):
        raise ConfigError(f"--figure {args.figure}: nothing to draw for {figure.file}")
    print(f"wrote {args.out} ({figure.caption})")
    return 0
