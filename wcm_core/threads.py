"""Threads of the compiled kernels and of BLAS: the one place that owns them.

On a shared 2-core machine threads must never make a run slower than one thread. Four
things made them so (measured, see docs/performance.md, "Threads"):

- numba's OpenMP layer is GNU libgomp, whose idle threads spin (``OMP_WAIT_POLICY``
  unset: about 300 000 spins) before they sleep. On a busy machine a spinning thread
  holds a core the other thread of the region needs: an empty ``prange`` launch cost
  23 ms instead of 0.08 ms. Here ``OMP_WAIT_POLICY=PASSIVE`` is set before libgomp
  loads (it reads the variable once, when it is loaded) and numba's layer priority
  prefers ``omp``, then ``tbb``, then ``workqueue``.
- OpenBLAS threads on the tall, narrow matrices of the coupling accelerators (a QR of
  243 × 40 took 49 ms on two BLAS threads under load, 0.7 ms on one). Our dense
  matrices are all small: BLAS runs on one thread unless ``[threads] blas`` says
  otherwise (``OPENBLAS_NUM_THREADS`` & co. set before numpy loads; for a numpy that
  is already loaded, threadpoolctl when installed, else OpenBLAS's own
  ``set_num_threads`` through ctypes).
- parallel regions too small to pay for their launch. :func:`region` runs a kernel on
  one thread below its measured size threshold (:data:`THRESHOLDS`); its serial path is
  the same parfor-compiled kernel on one thread, which libgomp runs on the calling
  thread without waking another (and which runs faster than the same loop compiled
  serially: the parfor's outlined body marks its arrays noalias).
- a machine whose other load leaves no core free (other sessions' processes, each
  group with its fair share of the CPU): a second thread then gets no more CPU and adds
  its synchronisation (5–11 % slower at load 14). Above the threshold :func:`region`
  times the kernel on 1 and on n threads and keeps the faster, trying the other one
  every tenth call.

The thread count a user sets: ``[threads] count`` in the scene, else the environment
variable ``WCM_THREADS``, else numba's pool (``NUMBA_NUM_THREADS``, default: all cores).

>>> threads_for("flow.assembly", 10)
1
"""

from __future__ import annotations

import contextlib
import os
import sys
import time
import warnings

#: one thread below this many elements (the per-kernel dispatch of :func:`region`): the
#: size where a second thread's gain is well above a passive launch (20–60 µs) and the
#: timing of :func:`region` pays (benchmarks/threads.py; docs/performance.md, "Threads")
THRESHOLDS = {
    "flow.assembly": 4000,          # Darcy element matrices and CSR gather
    "flow.gradients": 20000,        # pressure gradient and flux at element centres
    "flow.geometry_jacobian": 1000,  # ∂r/∂x of the monolithic u–p Newton
    "forming.explicit": 8000,       # explicit element kernel (once per explicit step)
    "forming.stiffness": 250,       # implicit element tangents (18 law calls per element)
}

#: the BLAS thread count when neither the scene nor the environment sets one
BLAS_THREADS = 1
_BLAS_VARS = ("OPENBLAS_NUM_THREADS", "MKL_NUM_THREADS", "BLIS_NUM_THREADS")
_OPENBLAS_SETTERS = ("openblas_set_num_threads", "openblas_set_num_threads64_",
                     "scipy_openblas_set_num_threads", "scipy_openblas_set_num_threads64_")

#: the last thread count :func:`region` chose for each kernel (for tests and reports)
decisions = {}
_count = None


def prepare_environment():
    """Set the variables that must be in place before libgomp, numba and BLAS load.

    Called when :mod:`wcm_core` is imported; values the user set are kept (a set
    ``GOMP_SPINCOUNT`` keeps libgomp's wait policy too). Returns the
    names of the libraries that were loaded already (their variable came too late).
    """
    late = []
    if "OMP_WAIT_POLICY" not in os.environ and "GOMP_SPINCOUNT" not in os.environ:
        os.environ["OMP_WAIT_POLICY"] = "PASSIVE"
        if _loaded("libgomp"):
            late.append("libgomp")
    if ("NUMBA_THREADING_LAYER" not in os.environ
            and "NUMBA_THREADING_LAYER_PRIORITY" not in os.environ):
        if "numba" in sys.modules:
            sys.modules["numba"].config.THREADING_LAYER_PRIORITY = ["omp", "tbb", "workqueue"]
        else:
            os.environ["NUMBA_THREADING_LAYER_PRIORITY"] = "omp tbb workqueue"
    if not any(v in os.environ for v in _BLAS_VARS):
        for v in _BLAS_VARS:
            os.environ[v] = str(BLAS_THREADS)
        if "numpy" in sys.modules:
            late.append("blas")
    return late


def _loaded(name):
    """Paths of the loaded shared libraries whose file name contains ``name`` (Linux)."""
    try:
        with open("/proc/self/maps") as fh:
            return sorted({ln.split()[-1] for ln in fh
                           if name in os.path.basename(ln.split()[-1]) and ".so" in ln})
    except OSError:
        return []


def limit_blas(n=None):
    """Set the thread count of the BLAS libraries loaded in this process.

    Parameters
    ----------
    n : int, optional
        Threads; None: the environment's ``OPENBLAS_NUM_THREADS`` or :data:`BLAS_THREADS`.

    Returns
    -------
    str
        How: "threadpoolctl", "ctypes" (OpenBLAS's own setter) or "none" (no BLAS found
        that could be set; the environment variables still hold for later loads).
    """
    if n is None:
        n = int(os.environ.get("OPENBLAS_NUM_THREADS", BLAS_THREADS))
    for v in _BLAS_VARS:        # for the libraries that load later and child processes
        os.environ[v] = str(n)
    try:
        from threadpoolctl import threadpool_limits
    except ImportError:
        pass
    else:
        threadpool_limits(limits=n, user_api="blas")
        return "threadpoolctl"
    import ctypes

    how = "none"
    for path in _loaded("openblas"):
        try:
            lib = ctypes.CDLL(path)
        except OSError:
            continue
        for sym in _OPENBLAS_SETTERS:
            if hasattr(lib, sym):
                getattr(lib, sym)(ctypes.c_int(n))
                how = "ctypes"
    return how


def pool_size():
    """Threads in numba's pool (``NUMBA_NUM_THREADS``; default: all cores)."""
    import numba

    return numba.config.NUMBA_NUM_THREADS


def configure(count=None, blas=None):
    """Set the thread count of the compiled kernels and of BLAS.

    Parameters
    ----------
    count : int, optional
        Kernel threads; None or 0: ``WCM_THREADS`` or else numba's pool size. More than
        the pool holds is cut to the pool (with a warning).
    blas : int, optional
        BLAS threads; None: the environment's or :data:`BLAS_THREADS`.

    Returns
    -------
    int
        The kernel thread count now in force.
    """
    import numba

    global _count
    pool = pool_size()
    if not count:
        count = int(os.environ.get("WCM_THREADS", 0)) or pool
    if count > pool:
        warnings.warn(f"{count} threads asked for, numba's pool has {pool} "
                      f"(NUMBA_NUM_THREADS): using {pool}", RuntimeWarning, stacklevel=2)
        count = pool
    _count = int(count)
    numba.set_num_threads(_count)
    limit_blas(blas)
    return _count


def count():
    """The configured kernel thread count (:func:`configure`; before it, the pool size)."""
    return _count if _count is not None else pool_size()


def threads_for(kernel, size, parallel=True):
    """The most threads :func:`region` may give ``kernel`` (a key of :data:`THRESHOLDS`)
    for ``size`` elements: one below the kernel's threshold or with ``parallel`` false,
    else the configured count."""
    if not parallel or size < THRESHOLDS[kernel]:
        return 1
    return count()


class Timings:
    """Wall time per unit of work of one kernel on one thread and on n threads.

    Exponential averages (weight :data:`Timings.WEIGHT` of the newest); every
    :data:`Timings.EXPLORE`-th call runs the slower choice once more, so that a change of
    the machine's load is seen.
    """

    WEIGHT = 0.3
    EXPLORE = 10

    def __init__(self):
        self.per_work = {}
        self.calls = 0

    def choose(self, n):
        """1 or n threads for the next call."""
        self.calls += 1
        for k in (1, n):            # measure both first
            if k not in self.per_work:
                return k
        fast, slow = sorted((1, n), key=lambda k: self.per_work[k])
        return slow if self.calls % self.EXPLORE == 0 else fast

    def record(self, k, seconds, work):
        t = seconds / max(work, 1)
        old = self.per_work.get(k)
        self.per_work[k] = t if old is None else (1 - self.WEIGHT) * old + self.WEIGHT * t


#: per kernel, its :class:`Timings` (kernels at or above their threshold only)
timings = {}
_clock = time.perf_counter


class Region:
    """What :func:`region` chose: ``threads``; ``work`` (default: the size) is what the
    time of the call is divided by; a caller whose call does a varying amount of work
    (explicit steps per coupling step) sets it before the block ends."""

    def __init__(self, threads, work):
        self.threads = threads
        self.work = work


@contextlib.contextmanager
def region(kernel, size, parallel=True):
    """Run the numba kernels called inside on one thread or on the configured count.

    One thread when :func:`threads_for` says so (small meshes, ``parallel`` false);
    otherwise whichever of 1 and n threads has been faster per unit of work on this
    kernel so far (:class:`Timings`): on a machine whose other load leaves no core free,
    a second thread only adds its synchronisation. The thread count is numba's setting
    of the calling thread; the previous one comes back after. The kernels' results do
    not depend on the choice (each element and each CSR entry is summed in a fixed
    order) except for the last bits of the explicit kernel's hourglass-energy sum.

    Examples
    --------
    >>> with region("forming.explicit", 64) as r:
    ...     r.threads
    1
    """
    import numba

    n = threads_for(kernel, size, parallel)
    tm = None
    if n > 1:
        tm = timings.setdefault(kernel, Timings())
        n = tm.choose(n)
    decisions[kernel] = n
    before = numba.get_num_threads()
    if n != before:
        numba.set_num_threads(n)
    r = Region(n, size)
    t0 = _clock()
    try:
        yield r
    finally:
        if tm is not None:
            tm.record(n, _clock() - t0, r.work)
        if n != before:
            numba.set_num_threads(before)


def report():
    """What is in force: kernel threads, numba's threading layer (None before the first
    parallel launch), libgomp's wait policy, BLAS threads asked for, and the last
    dispatch decision per kernel (the ``threads`` entry of a run's summary)."""
    import numba

    try:
        layer = numba.threading_layer()
    except ValueError:
        layer = None
    return {"count": count(), "layer": layer,
            "omp_wait_policy": os.environ.get("OMP_WAIT_POLICY"),
            "blas": os.environ.get("OPENBLAS_NUM_THREADS"), "decisions": dict(decisions)}


prepare_environment()

__all__ = ["BLAS_THREADS", "THRESHOLDS", "Region", "Timings", "configure", "count",
           "decisions", "limit_blas", "pool_size", "prepare_environment", "region", "report",
           "threads_for", "timings"]
