"""The ``wcm`` command line: run, validate, reference (scene keys or registry fields)."""

from __future__ import annotations

import argparse
import os
import sys

from .errors import RunError, WcmError


def _parser():
    p = argparse.ArgumentParser(
        prog="wcm",
        description="Coupled process simulation of wet compression molding (units mm-N-s-t, "
                    "MPa). Outputs: summary.json, history.csv, probes/*.csv, result.pvd + "
                    "vtk/*.vtu (open result.pvd in ParaView), *.png plots.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command")
    r = sub.add_parser("run", help="run a scene")
    r.add_argument("scene", help="scene TOML file")
    r.add_argument("--out", help="output directory (default: out/<scene name>)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    v = sub.add_parser("validate", help="check a scene without running it")
    v.add_argument("scene", help="scene TOML file")
    f = sub.add_parser("reference", help="print the reference of all scene keys (Markdown)")
    f.add_argument("--fields", action="store_true",
                   help="the table of registry fields instead (docs/fields.md)")
    f.add_argument("--output", help="write to this file instead of stdout")
    return p


def main(argv=None):
    """Entry point of the ``wcm`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    from . import __version__

    if args.version:
        print(f"wcm {__version__}")
        return 0
    if args.command is None:
        _parser().print_help()
        return 0
    from .driver import Simulation
    from .scene import load_scene, reference_markdown

    try:
        if args.command == "reference":
            if args.fields:
                from .fields_doc import fields_markdown

                text = fields_markdown()
            else:
                text = reference_markdown()
            if args.output:
                with open(args.output, "w") as fh:
                    fh.write(text)
            else:
                sys.stdout.write(text)
            return 0
        if args.command == "validate":
            scene = load_scene(args.scene)
            sim = Simulation(scene)  # builds the mesh and submodels: regions and fields checked
            sim.close()
            print(f"{args.scene}: valid; submodels: "
                  f"{', '.join(m.section for m in sim.submodels) or 'none'}; "
                  f"coupling: {scene['coupling']['scheme']}; mesh: {sim.mesh.n_nodes} nodes, "
                  f"{sim.mesh.n_elements} elements")
            return 0
        scene = load_scene(args.scene)
        out = args.out or os.path.join("out", scene["scene"]["name"])
        sim = Simulation(scene, out_dir=out, progress=not args.quiet)
        res = sim.run()
        s = res.summary
        print(f"{s['scene']}: {s['status']} at t = {s['t']:g} s in {s['coupling_steps']} "
              f"coupling steps, {s['wall_time_s']:.2f} s wall; outputs in {out}/")
        return 0
    except RunError as exc:
        print(f"wcm: run failed: {exc}", file=sys.stderr)
        return 2
    except WcmError as exc:
        print(f"wcm: error: {exc}", file=sys.stderr)
        return 1


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
