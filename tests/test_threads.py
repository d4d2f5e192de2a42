"""Thread settings of wcm_core.threads: small scenes take the serial path, BLAS is limited,
the libgomp wait policy is set before libgomp loads."""

import os
import subprocess
import sys

import pytest

from wcm_core import Simulation, threads
from wcm_coupling.cases import terzaghi_scene

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
two_threads = pytest.mark.skipif(threads.pool_size() < 2, reason="numba's pool has < 2 threads")


@two_threads
def test_small_scene_kernels_run_serially_with_two_threads():
    scene = terzaghi_scene("iqn-ils", nz=8, dt=0.05, end=0.05)
    scene["threads"] = {"count": 2}
    threads.decisions.clear()
    sim = Simulation(scene)
    assert threads.count() == 2
    while not sim.done:
        sim.step()
    sim.finish()
    # the strong column runs the explicit element kernel, the Darcy assembly and the
    # centre gradients
    assert threads.decisions == {"forming.explicit": 1, "flow.assembly": 1,
                                 "flow.gradients": 1}
    threads.configure()


@two_threads
def test_large_meshes_get_the_configured_threads():
    threads.configure(2)
    try:
        for kernel, n in threads.THRESHOLDS.items():
            assert threads.threads_for(kernel, n - 1) == 1
            assert threads.threads_for(kernel, n) == 2
            assert threads.threads_for(kernel, n, parallel=False) == 1
        threads.configure(1)
        assert threads.threads_for("flow.assembly", 10**7) == 1
    finally:
        threads.configure()


def test_region_restores_the_thread_count():
    import numba

    before = numba.get_num_threads()
    with threads.region("flow.assembly", 1) as r:
        assert r.threads == 1 and numba.get_num_threads() == 1
    assert numba.get_num_threads() == before


@two_threads
@pytest.mark.parametrize("cost, expected", [({1: 1.0, 2: 1.2}, 1), ({1: 1.0, 2: 0.6}, 2)])
def test_region_keeps_the_faster_choice(monkeypatch, cost, expected):
    # a fake clock: a call on k threads takes cost[k] seconds
    now = [0.0]
    monkeypatch.setattr(threads, "_clock", lambda: now[0])
    monkeypatch.setattr(threads, "timings", {})
    threads.configure(2)
    try:
        n = threads.THRESHOLDS["flow.assembly"]
        chosen = []
        for _ in range(50):
            with threads.region("flow.assembly", n) as r:
                now[0] += cost[r.threads]
            chosen.append(r.threads)
    finally:
        threads.configure()
    # both measured first, then the faster, the other once every tenth call
    assert sorted(chosen[:2]) == [1, 2]
    assert chosen[2:].count(expected) == 48 - 5      # calls 10, 20, ..., 50 explore


def _child(code, **env):
    e = {k: v for k, v in os.environ.items()
         if k not in ("OMP_WAIT_POLICY", "GOMP_SPINCOUNT", "OPENBLAS_NUM_THREADS",
                      "MKL_NUM_THREADS", "BLIS_NUM_THREADS", "WCM_THREADS")}
    e.update(env, PYTHONPATH=ROOT)
    out = subprocess.run([sys.executable, "-c", code], env=e, capture_output=True, text=True,
                         timeout=120)
    assert out.returncode == 0, out.stderr
    return out.stdout.split()


PROBE = """
import ctypes, os
{first}
from wcm_core import threads
threads.configure()
n = []
for p in threads._loaded("openblas"):
    lib = ctypes.CDLL(p)
    for s in ("scipy_openblas_get_num_threads64_", "scipy_openblas_get_num_threads",
              "openblas_get_num_threads"):
        if hasattr(lib, s):
            n.append(getattr(lib, s)())
print(os.environ["OMP_WAIT_POLICY"], *n)
"""


@pytest.mark.parametrize("first", ["import numpy, scipy.linalg", "import wcm_core"])
def test_blas_runs_on_one_thread_and_libgomp_waits_passively(first):
    # numpy first: OpenBLAS has read the (unset) variable already; its setter must act
    out = _child(PROBE.format(first=first))
    assert out[0] == "PASSIVE"
    if len(out) == 1:
        pytest.skip("no OpenBLAS loaded")
    assert out[1:] == ["1"] * (len(out) - 1)


def test_user_settings_are_kept():
    out = _child(PROBE.format(first="import wcm_core"), OMP_WAIT_POLICY="ACTIVE",
                 OPENBLAS_NUM_THREADS="2")
    assert out[0] == "ACTIVE"
    assert all(v == "2" for v in out[1:])
