"""The ``wcm`` command line: run, validate, study, reference (scene keys or registry fields)."""

from __future__ import annotations

import argparse
import os
import sys
import warnings

from .errors import RunError, SceneError, WcmError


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
    _study_parser(sub)
    f = sub.add_parser("reference", help="print the reference of all scene keys (Markdown)")
    f.add_argument("--fields", action="store_true",
                   help="the table of registry fields instead (docs/fields.md)")
    f.add_argument("--output", help="write to this file instead of stdout")
    return p


def _study_parser(sub):
    s = sub.add_parser("study", help="work–precision study of a scene (error against run time "
                                     "across schemes, integrators, steps, meshes)")
    s.add_argument("scene", help="scene TOML file")
    s.add_argument("--out", help="output directory (default: out/<scene name>/study)")
    s.add_argument("--schemes", nargs="+",
                   help="weak, strong-{constant,aitken,iqn-ils}[+fs], monolithic, "
                        "monolithic-bdf2, or all "
                        "(default: weak strong-iqn-ils strong-iqn-ils+fs monolithic)")
    s.add_argument("--integrators", nargs="+", choices=("explicit", "implicit"),
                   help="forming integrators (default: the scene's)")
    g = s.add_mutually_exclusive_group()
    g.add_argument("--steps", nargs="+", type=float, help="coupling steps [s]")
    g.add_argument("--step-factors", nargs="+", type=float,
                   help="factors of the scene's time.step (default: 1 0.5)")
    s.add_argument("--refine", nargs="+", type=int, default=[1],
                   help="mesh refinement factors (default: 1)")
    s.add_argument("--target", type=float, help="error the report's cheapest run must reach")
    s.add_argument("--workers", type=int, default=2, help="worker processes (default: 2)")
    s.add_argument("--reference", choices=("exact", "fine"),
                   help="exact: the scene's [study] reference; fine: a fine monolithic run "
                        "(default: the scene's choice)")
    s.add_argument("--norm", choices=("max", "l2"), default="max", help="error norm")
    s.add_argument("--fields", nargs="+", choices=("pressure", "displacement"),
                   help="fields of the error (default: pressure for an exact reference, "
                        "both against a fine run)")
    s.add_argument("--quick", action="store_true", help="coarse: weak and strong IQN-ILS only")
    s.add_argument("--stability", action="store_true",
                   help="the stability matrix of the scene instead (wcm_core.stability)")
    s.add_argument("--quiet", action="store_true", help="no progress lines")


def stability_columns(schemes):
    """The stability matrix's column keys for ``wcm study --schemes`` labels.

    The study names strong variants ``strong-ACCEL[+fs]``, the matrix ``ACCEL[+fs]``;
    ``None`` or ``all`` is every column.

    >>> stability_columns(["weak", "strong-iqn-ils+fs", "monolithic"])
    ['weak', 'iqn-ils+fs', 'monolithic']
    """
    if not schemes or "all" in schemes:
        return None
    return [s.removeprefix("strong-") for s in schemes]


def _study(args, scene):
    out = args.out or os.path.join("out", scene["scene"]["name"], "study")
    if args.stability:
        from .stability import run_stability

        run_stability(scene, out, schemes=stability_columns(args.schemes),
                      workers=args.workers, progress=not args.quiet)
        print(f"stability matrix written to {out}/")
        return 0
    from .study import run_study

    try:
        res = run_study(scene, out, schemes=args.schemes, integrators=args.integrators,
                        steps=args.steps, step_factors=args.step_factors, refine=args.refine,
                        target=args.target, workers=args.workers, reference=args.reference,
                        norm=args.norm, fields=args.fields, quick=args.quick,
                        progress=not args.quiet)
    except SceneError:
        raise                   # names the scene key (study.reference) itself
    except ValueError as exc:
        raise RunError(f"wcm study: {exc}") from None
    n_ok = sum(r["status"] == "converged" for r in res["rows"])
    print(f"{scene['scene']['name']}: {n_ok}/{len(res['rows'])} runs converged; "
          f"{', '.join(os.path.basename(p) for p in res['paths'].values())} in {out}/")
    best = res["cheapest"]
    if args.target is not None:
        print(f"cheapest run under {args.target:g}: " + (
            f"{best['scheme']} ({best['integrator']}), step {best['step']:g} s, refinement "
            f"{best['refinement']}, error {best['error']:.3g}, {best['wall_s']:.2f} s"
            if best else "none"))
    return 0


def _one_line_warning(message, category, filename, lineno, line=None):
    """Warnings on the command line as one line: the category and the message (the
    library line that issued it means nothing to a user of a scene)."""
    return f"{category.__name__}: {message}\n"


def main(argv=None):
    """Entry point of the ``wcm`` console script; returns the exit code."""
    args = _parser().parse_args(argv)
    warnings.formatwarning = _one_line_warning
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
        if args.command == "study":
            return _study(args, scene)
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
