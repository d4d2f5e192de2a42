"""The ``wcm`` command line: run, validate, study, sweep, reference (scene keys or registry
fields).

Every subcommand ends with one of the exit codes of :data:`EXIT_CODES` and reports a
user error as one line on stderr (``wcm: error: ...``), never a traceback;
docs/reliability.md lists what is checked and what a user sees.
"""

from __future__ import annotations

import argparse
import os
import signal
import sys
import warnings

from .errors import OutputError, RunError, SceneError, WcmError

#: exit codes of every subcommand (``wcm run --help`` lists them)
EXIT_DONE, EXIT_REFUSED, EXIT_FAILED, EXIT_INTERRUPTED, EXIT_USAGE = 0, 1, 2, 3, 64
EXIT_CODES = {
    EXIT_DONE: "done",
    EXIT_REFUSED: "refused: the scene (or a file or folder given) is invalid, nothing ran",
    EXIT_FAILED: "the run failed (summary.json says why, outputs up to the failure)",
    EXIT_INTERRUPTED: "interrupted by Ctrl-C or SIGTERM (summary.json status "
                      "\"interrupted\", checkpoint.pkl written)",
    EXIT_USAGE: "usage error on the command line (unknown option, missing argument)",
}
_EPILOG = "exit codes: " + "; ".join(f"{k} {v}" for k, v in EXIT_CODES.items())


class _Parser(argparse.ArgumentParser):
    """argparse with its own exit code for usage errors (argparse's 2 is a failed run)."""

    def error(self, message):
        self.print_usage(sys.stderr)
        self.exit(EXIT_USAGE, f"{self.prog}: error: {message}\n")


def _parser():
    p = _Parser(
        prog="wcm", epilog=_EPILOG,
        description="Coupled process simulation of wet compression molding (units mm-N-s-t, "
                    "MPa). Outputs: summary.json, history.csv, probes/*.csv, result.pvd + "
                    "vtk/*.vtu (open result.pvd in ParaView), *.png plots.")
    p.add_argument("--version", action="store_true", help="print the version and exit")
    sub = p.add_subparsers(dest="command")
    r = sub.add_parser("run", help="run a scene", epilog=_EPILOG,
                       description="Run a scene. Ctrl-C or SIGTERM ends the run after the "
                                   "current step with status \"interrupted\" and a "
                                   "checkpoint; a second Ctrl-C stops at once.")
    r.add_argument("scene", help="scene TOML file")
    r.add_argument("--out", help="output directory (default: out/<scene name>)")
    r.add_argument("--overwrite", action="store_true",
                   help="the output directory holds another run: remove its files first "
                        "(otherwise the run is refused)")
    r.add_argument("--quiet", action="store_true", help="no progress bar")
    r.add_argument("--checkpoint-every", metavar="N|TIME",
                   help="write checkpoint.pkl into the output folder every N coupling steps "
                        "(25) or every so much wall time (30s, 10min, 2h)")
    r.add_argument("--restart", metavar="DIR",
                   help="continue the run in DIR from its checkpoint.pkl (same scene); its "
                        "outputs are appended to, as if the run had not stopped")
    v = sub.add_parser("validate", help="check a scene without running it", epilog=_EPILOG)
    v.add_argument("scene", help="scene TOML file")
    _study_parser(sub)
    _sweep_parser(sub)
    f = sub.add_parser("reference", help="print the reference of all scene keys (Markdown)",
                       epilog=_EPILOG)
    f.add_argument("--fields", action="store_true",
                   help="the table of registry fields instead (docs/fields.md)")
    f.add_argument("--output", help="write to this file instead of stdout")
    return p


def _study_parser(sub):
    s = sub.add_parser("study", help="work–precision study of a scene (error against run time "
                                     "across schemes, integrators, steps, meshes)",
                       epilog=_EPILOG)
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
    s.add_argument("--workers", type=int, default=2,
                   help="worker processes at a time, a fresh one per run (default: 2)")
    s.add_argument("--timeout", type=float,
                   help="wall-clock limit of one run [s] (default: none; --stability: 300)")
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


def _sweep_parser(sub):
    w = sub.add_parser("sweep", help="parameter sweep: run a scene for lists of values of "
                                     "its keys (local processes or a Dask cluster)",
                       epilog=_EPILOG + "; a sweep exits 2 when a variant failed or was "
                                        "refused (the others are finished)")
    w.add_argument("scene", help="scene TOML file")
    w.add_argument("--set", action="append", required=True, metavar="KEY=V1,V2,...",
                   help="a scene key and its values, e.g. tools[0].friction.tau_max=1e-5,"
                        "1e-4 (repeat for more keys)")
    w.add_argument("--zip", action="store_true",
                   help="pair the i-th values of every --set (default: all combinations)")
    w.add_argument("--out", help="sweep folder (default: out/<scene name>/sweep)")
    w.add_argument("--workers", type=int, default=2, help="local worker processes (default 2)")
    w.add_argument("--dask", metavar="ADDRESS",
                   help="run on this Dask scheduler (tcp://HOST:PORT; pip install -e "
                        "'.[dask]')")
    w.add_argument("--outputs", nargs="+", metavar="COLUMN",
                   help="history columns whose last value is tabulated and plotted")
    w.add_argument("--checkpoint-every", metavar="N|TIME",
                   help="checkpoint each run (a sweep run again continues from there)")
    w.add_argument("--quiet", action="store_true", help="no progress lines")


def _sweep(args, scene):
    from .sweep import parse_set
    from .sweep_run import run_sweep

    sets = [parse_set(s) for s in args.set]
    out = args.out or os.path.join("out", scene["scene"]["name"], "sweep")
    try:
        rows = run_sweep(args.scene, sets, out, zip_=args.zip, workers=args.workers,
                         dask=args.dask, outputs=args.outputs,
                         checkpoint_every=args.checkpoint_every, progress=not args.quiet)
    except KeyboardInterrupt:
        print(f"wcm: sweep interrupted; {out}/sweep.csv lists the finished variants; run "
              f"the same command again to continue", file=sys.stderr)
        return EXIT_INTERRUPTED
    ok = sum(r["status"] == "completed" for r in rows)
    print(f"{scene['scene']['name']}: {ok}/{len(rows)} variants completed; sweep.csv in {out}/")
    return EXIT_DONE if ok == len(rows) else EXIT_FAILED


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
                      workers=args.workers, progress=not args.quiet,
                      timeout=args.timeout or 300.0)
        print(f"stability matrix written to {out}/")
        return 0
    from .study import run_study

    try:
        res = run_study(scene, out, schemes=args.schemes, integrators=args.integrators,
                        steps=args.steps, step_factors=args.step_factors, refine=args.refine,
                        target=args.target, workers=args.workers, reference=args.reference,
                        norm=args.norm, fields=args.fields, quick=args.quick,
                        progress=not args.quiet, timeout=args.timeout)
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


def _write_text(path, text):
    try:
        with open(path, "w", encoding="utf-8") as fh:
            fh.write(text)
    except OSError as exc:
        raise OutputError(f"cannot write '{path}': {exc.strerror or exc}") from None


def _validate(args):
    from .driver import Simulation
    from .scene import load_scene

    scene = load_scene(args.scene)
    _announce_compile(scene)
    sim = Simulation(scene)  # builds the mesh and submodels: regions and fields checked
    sim.close()
    mem = sim.size["memory_bytes"]
    print(f"{args.scene}: valid; submodels: "
          f"{', '.join(m.section for m in sim.submodels) or 'none'}; "
          f"coupling: {scene['coupling']['scheme']}; mesh: {sim.mesh.n_nodes} nodes, "
          f"{sim.mesh.n_elements} elements; about {sim.size['coupling_steps']} coupling "
          f"steps and {mem / 2**20:.0f} MiB")
    return EXIT_DONE


class _Signals:
    """SIGINT/SIGTERM during ``wcm run``: the first asks the run to stop after its step
    (status "interrupted", a checkpoint), a second one (or one before the run exists)
    stops at once."""

    def __init__(self):
        self.sim = None
        self.old = {}

    def __enter__(self):
        for s in (signal.SIGINT, signal.SIGTERM):
            self.old[s] = signal.signal(s, self._handle)
        return self

    def _handle(self, signum, frame):
        if self.sim is None or self.sim.stop_requested:
            raise KeyboardInterrupt(signal.Signals(signum).name)
        self.sim.request_stop(signal.Signals(signum).name)

    def __exit__(self, *exc):
        for s, h in self.old.items():
            signal.signal(s, h)
        return False


def _announce_compile(scene):
    """The one line a first run prints while numba compiles (wcm_core.jitcache)."""
    from .jitcache import announce_compile
    from .plugins import coupling_schemes
    from .scene import active_submodels

    announce_compile([*active_submodels(scene), coupling_schemes.get(
        scene["coupling"]["scheme"])])


def _restart_checkpoint(args):
    """The checkpoint of ``--restart DIR`` (``--out``, if given, must be DIR)."""
    from .run_control import CHECKPOINT

    d = args.restart
    if args.out and os.path.abspath(args.out) != os.path.abspath(d):
        raise OutputError(f"--restart {d} continues the run in '{d}': leave out --out "
                          f"(or give --out {d})")
    if not os.path.isdir(d):
        raise OutputError(f"--restart: '{d}' is not a folder")
    path = os.path.join(d, CHECKPOINT)
    if not os.path.isfile(path):
        raise OutputError(f"--restart: no {CHECKPOINT} in '{d}' (a run writes it when "
                          f"interrupted, or with --checkpoint-every)")
    return path


def _run(args):
    from .driver import Simulation
    from .scene import load_scene

    scene = load_scene(args.scene)
    _announce_compile(scene)
    if args.command == "study":
        return _study(args, scene)
    if args.command == "sweep":
        return _sweep(args, scene)
    out = args.out or os.path.join("out", scene["scene"]["name"])
    restart = None
    if getattr(args, "restart", None):
        restart = _restart_checkpoint(args)
        out = args.restart
    with _Signals() as sig:
        sig.sim = Simulation(scene, out_dir=out, progress=not args.quiet,
                             overwrite=args.overwrite, restart=restart,
                             checkpoint_every=args.checkpoint_every)
        res = sig.sim.run()
    s = res.summary
    if s["status"] == "interrupted":
        print(f"wcm: interrupted ({s['diagnostic']['reason']}) at t = {s['t']:g} s "
              f"after {s['coupling_steps']} coupling steps; outputs and checkpoint.pkl in "
              f"{out}/", file=sys.stderr)
        return EXIT_INTERRUPTED
    print(f"{s['scene']}: {s['status']} at t = {s['t']:g} s in {s['coupling_steps']} "
          f"coupling steps, {s['wall_time_s']:.2f} s wall; outputs in {out}/")
    return EXIT_DONE


def main(argv=None):
    """Entry point of the ``wcm`` console script; returns the exit code
    (:data:`EXIT_CODES`)."""
    args = _parser().parse_args(argv)
    warnings.formatwarning = _one_line_warning
    from . import __version__

    if args.version:
        print(f"wcm {__version__}")
        return EXIT_DONE
    if args.command is None:
        _parser().print_help()
        return EXIT_DONE
    try:
        if args.command == "reference":
            if args.fields:
                from .fields_doc import fields_markdown

                text = fields_markdown()
            else:
                from .scene import reference_markdown

                text = reference_markdown()
            if args.output:
                _write_text(args.output, text)
            else:
                sys.stdout.write(text)
            return EXIT_DONE
        if args.command == "validate":
            return _validate(args)
        return _run(args)
    except RunError as exc:
        print(f"wcm: run failed: {exc}", file=sys.stderr)
        return EXIT_FAILED
    except WcmError as exc:
        print(f"wcm: error: {exc}", file=sys.stderr)
        return EXIT_REFUSED
    except OSError as exc:       # an output that cannot be written during the run
        where = f" '{exc.filename}'" if getattr(exc, "filename", None) else ""
        print(f"wcm: run failed: cannot write{where}: {exc.strerror or exc}", file=sys.stderr)
        return EXIT_FAILED
    except MemoryError:
        print("wcm: run failed: out of memory (make the mesh coarser: mesh.elements)",
              file=sys.stderr)
        return EXIT_FAILED
    except KeyboardInterrupt as exc:
        what = str(exc) or "SIGINT"
        print(f"wcm: interrupted ({what}) before the run could stop cleanly", file=sys.stderr)
        return EXIT_INTERRUPTED


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
