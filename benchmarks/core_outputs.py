"""Cost of the driver and the writers per coupling step, against a run without outputs.

A test-only-style submodel (prescribed uniform thickness change, two nodal fields and
one element field) on stacks of growing size; per coupling step: the bare driver
(registry, finite-value checks, history row), + history.csv, + a 101-point line probe,
+ one VTU per step. Prints ms per step, ratios to the bare driver, and µs per node.

    python benchmarks/core_outputs.py [--sizes 50 100 200]

Measured 2026-12-12 (shared 2-core machine): bare driver 0.05 / 0.5 / 0.6 ms per step at
2.8k / 10k / 38k nodes; history.csv adds < 0.5 ms; a 101-point line probe ~1 ms (it
rewrote the whole CSV at every sample before: 5 ms and growing with the run); one VTU
per step 12 / 42 / 155 ms, 4.1–4.5 µs per node (linear in size): write VTU at an
interval (output.vtu_interval) on large meshes.
"""

import argparse
import tempfile
import time

import numpy as np

from wcm_core import Submodel, register_submodel
from wcm_core.driver import Simulation
from wcm_core.schema import Section


@register_submodel
class _Squash(Submodel):
    section = "bench_squash"
    schema = Section({})

    def declare(self, registry, mesh):
        super().declare(registry, mesh)
        for name, loc, shape in (("coordinates", "node", (3,)), ("bench_p", "node", ()),
                                 ("bench_e", "element", ())):
            registry.declare(name, loc, shape, "1", self.section)

    def setup(self, registry, mesh):
        super().setup(registry, mesh)
        self.t = 0.0
        self._publish()

    def _publish(self):
        x = self.mesh.points.copy()
        x[:, 2] *= 1.0 - 0.1 * self.t
        self.registry.publish("coordinates", x, self.section)
        self.registry.publish("bench_p", x[:, 0] * 0.01 + self.t, self.section)
        self.registry.publish("bench_e", np.full(self.mesh.n_elements, self.t), self.section)

    def advance(self, t, dt):
        self.t = t + dt
        self._publish()


def scene(n, probes, vtu):
    out = {"vtu": vtu, "plots": False, "probes": []}
    if probes:
        out["probes"] = [{"name": "line", "line": [[0.0, 5.0, 1.0], [100.0, 5.0, 1.0]],
                          "n": 101, "fields": ["bench_p", "bench_e"]}]
    return {"time": {"end": 1.0, "step": 0.05},
            "mesh": {"size": [100.0, 10.0], "elements": [n, n // 10],
                     "plies": {"count": 8, "thickness": 0.25}},
            "bench_squash": {}, "output": out}


def per_step(sc, out_dir):
    sim = Simulation(sc, out_dir=out_dir)
    t0 = time.perf_counter()
    while not sim.done:
        sim.step()
    dt = (time.perf_counter() - t0) / sim.n_steps
    sim.close()
    return dt, sim.mesh.n_nodes


def main():
    ap = argparse.ArgumentParser()
    ap.add_argument("--sizes", type=int, nargs="+", default=[50, 100, 200])
    args = ap.parse_args()
    print(f"{'nodes':>8} {'bare ms':>9} {'+history':>9} {'+probe':>9} {'+vtu':>9} "
          f"{'vtu/bare':>9} {'vtu us/node':>12}")
    for n in args.sizes:
        with tempfile.TemporaryDirectory() as d:
            bare, nodes = per_step(scene(n, False, False), None)
            hist, _ = per_step(scene(n, False, False), d + "/h")
            probe, _ = per_step(scene(n, True, False), d + "/p")
            vtu, _ = per_step(scene(n, True, True), d + "/v")
        print(f"{nodes:8d} {bare * 1e3:9.2f} {hist * 1e3:9.2f} {probe * 1e3:9.2f} "
              f"{vtu * 1e3:9.2f} {vtu / bare:9.1f} {vtu / nodes * 1e6:12.2f}")


if __name__ == "__main__":
    main()
