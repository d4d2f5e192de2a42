"""Worker processes of the study and the stability matrix: one fresh process per case.

:func:`run_cases` runs ``fn(task)`` for every task in a process of its own, at most
``workers`` at a time, each with a wall-clock limit. A fresh process per case keeps one
case's state (numba threads, a half-finished Newton, a leaked array) out of the next and
lets a case over its limit be killed. The processes come from a fork server: a parent
that already ran OpenMP code (numba, BLAS — a test session has) cannot fork safely (GNU
OpenMP terminates the child); ``spawn`` where there is no fork server.

A case that runs over the limit is killed (status ``timeout``), one whose process dies
or whose ``fn`` raises is reported (status ``error``, with the exit code or the
exception and its file and line); either becomes the row the caller's ``fail_row(task,
status, message, wall_s)`` builds, so that one crash never loses the other rows. Every
row gets ``load_avg``, the machine's 1-minute load average when the case ended: a wall
time on a shared machine means little without it.
"""

from __future__ import annotations

import math
import multiprocessing as mp
import os
import time
import traceback

_FAILED = "__wcm_case_failed__"


def load_average():
    """The 1-minute load average (NaN where the system has none)."""
    try:
        return os.getloadavg()[0]
    except (AttributeError, OSError):
        return math.nan


def load_range(rows):
    """``"a–b"``: the smallest and largest ``load_avg`` of the rows ("" when none)."""
    v = [r["load_avg"] for r in rows if math.isfinite(r.get("load_avg", math.nan))]
    if not v:
        return ""
    lo, hi = min(v), max(v)
    return f"{lo:.1f}" if f"{lo:.1f}" == f"{hi:.1f}" else f"{lo:.1f}–{hi:.1f}"


def _call(fn, task):
    try:
        return fn(task)
    except Exception as exc:  # noqa: BLE001 - a bug in fn becomes the case's row
        tb = traceback.extract_tb(exc.__traceback__)[-1]
        return {_FAILED: f"{type(exc).__name__}: {exc} "
                         f"({os.path.basename(tb.filename)}:{tb.lineno})"}


def _child(fn, task, conn):
    conn.send(_call(fn, task))
    conn.close()


def _context():
    if "forkserver" in mp.get_all_start_methods():
        ctx = mp.get_context("forkserver")
        ctx.set_forkserver_preload(["wcm_core", __name__])
        return ctx
    return mp.get_context("spawn")


def _died(p):
    p.join(5)
    return f"worker died without a result (exit code {p.exitcode})"


def _finish(row, task, fail_row, wall):
    if isinstance(row, dict) and _FAILED in row:
        row = fail_row(task, "error", row[_FAILED], wall)
    row["load_avg"] = load_average()
    return row


def run_cases(fn, tasks, fail_row, workers=2, timeout=None, on_done=None):
    """Run ``fn(task)`` for each task, each in a fresh process.

    Parameters
    ----------
    fn : callable
        A module-level function (it is pickled to the worker) that takes a task and
        returns a dict row; it should not raise (if it does, the row is ``fail_row``'s).
    tasks : list
        Picklable tasks.
    fail_row : callable
        ``fail_row(task, status, message, wall_s)`` → the row of a case that gave none:
        status ``"timeout"`` or ``"error"``.
    workers : int
        Processes at a time; 0 runs the cases in this process, one after the other,
        without a time limit (for debugging).
    timeout : float, optional
        Wall-clock limit of one case [s] (None: no limit).
    on_done : callable, optional
        ``on_done(k, i, row)`` as each case ends (k: cases done so far, i: its index).

    Returns
    -------
    list of dict
        The rows in the order of ``tasks``, each with ``load_avg``.
    """
    rows = [None] * len(tasks)
    done = 0

    def finished(i, row):
        nonlocal done
        rows[i] = row
        done += 1
        if on_done is not None:
            on_done(done, i, row)

    if workers < 1:
        for i, task in enumerate(tasks):
            t0 = time.perf_counter()
            finished(i, _finish(_call(fn, task), task, fail_row, time.perf_counter() - t0))
        return rows
    ctx = _context()
    todo = list(range(len(tasks)))
    running = []   # (index, process, connection, start)
    while todo or running:
        while todo and len(running) < workers:
            i = todo.pop(0)
            a, b = ctx.Pipe(duplex=False)
            p = ctx.Process(target=_child, args=(fn, tasks[i], b), daemon=True)
            p.start()
            b.close()
            running.append((i, p, a, time.perf_counter()))
        still = []
        for i, p, conn, t0 in running:
            wall = time.perf_counter() - t0
            # a process that has just sent its row and exited still has it in the pipe
            if conn.poll(0.02) or (not p.is_alive() and conn.poll(0)):
                try:
                    row = conn.recv()
                except EOFError:
                    row = fail_row(tasks[i], "error", _died(p), wall)
            elif not p.is_alive():
                row = fail_row(tasks[i], "error", _died(p), wall)
            elif timeout is not None and wall > timeout:
                p.kill()
                row = fail_row(tasks[i], "timeout", f"killed after the {timeout:g} s limit",
                               wall)
            else:
                still.append((i, p, conn, t0))
                continue
            p.join(5)
            conn.close()
            finished(i, _finish(row, tasks[i], fail_row, wall))
        running = still
        if running:
            time.sleep(0.05)
    return rows
