import numpy as np

from wcm_core.mesh import Mesh, stack_mesh
from wcm_coupling.fluid_force import force_split, nodal_fluid_force, pressure_gradient


def distorted(seed=0):
    m = stack_mesh((3.0, 2.0), (3, 2), [0.5, 0.5], elements_through=2)
    p = m.points.copy()
    inner = np.all((p > 1e-9) & (p < [3 - 1e-9, 2 - 1e-9, 1 - 1e-9]), axis=1)
    p[inner] += np.random.default_rng(seed).uniform(-0.1, 0.1, (inner.sum(), 3))
    return Mesh(p, m.cells, faces=m.faces), p


def test_uniform_pressure_on_immersed_block_gives_no_force():
    m, p = distorted()
    pr = np.full(m.n_nodes, 0.37)
    f = nodal_fluid_force(p, m.cells, pr, m.boundary_faces())
    scale = 0.37 * 1.0  # p times a face area
    assert np.max(np.abs(f)) < 1e-13 * scale
    # without the immersed faces the boundary term remains: ∮ N_a p n da, net zero
    f_open = nodal_fluid_force(p, m.cells, pr)
    assert np.max(np.abs(f_open)) > 0.01 and np.allclose(f_open.sum(axis=0), 0, atol=1e-13)


def test_linear_pressure_total_force_is_minus_gradient_times_volume():
    m, p = distorted(1)
    g = np.array([0.2, -0.1, 0.3])
    pr = p @ g + 1.0
    f = nodal_fluid_force(p, m.cells, pr, m.boundary_faces())
    vol = m.volumes(p).sum()
    assert np.allclose(f.sum(axis=0), -g * vol, rtol=1e-12)
    assert np.allclose(pressure_gradient(p, m.cells, pr), g, rtol=1e-12)


def test_split_sums_to_minus_gradient():
    m, p = distorted(2)
    g = np.array([0.0, 0.0, -0.5])
    phi = np.full(m.n_elements, 0.45)
    b, d = force_split(p, m.cells, p @ g, phi)
    assert np.allclose(b + d, -g)
    assert np.allclose(b, -0.45 * g)
