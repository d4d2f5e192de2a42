"""The kinematic (pin-jointed net) draping reference: edge lengths, geodesic generators,
symmetry, and convergence to the Chebyshev net's sine-Gordon equation on a sphere."""

import math

import numpy as np
import pytest

from wcm_forming.kinematic_drape import (
    HeightSurface,
    Sphere,
    chebyshev_sphere_angle,
    drape,
    hemisphere_on_plane,
)

R = 50.0


@pytest.fixture(scope="module")
def sphere_nets():
    """Nets on a sphere covering 0 ≤ |u|, |v| ≤ 40 mm with 10, 20 and 40 cells."""
    return {n: drape(Sphere(R), (0.0, 0.0, R), 40.0 / n, n) for n in (10, 20, 40)}


@pytest.fixture(scope="module")
def chebyshev():
    """ω_uv = −sin ω/R² on [0, 40]², 201² points (spacing 0.2 mm)."""
    return chebyshev_sphere_angle(40.0, R, cells=400)


def test_edges_keep_their_length(sphere_nets):
    """Every net edge has the fabric's length s to round-off (inextensible yarns)."""
    for n, net in sphere_nets.items():
        assert net.valid().all()
        lengths = net.edge_lengths()
        assert len(lengths) == 2 * (2 * n) * (2 * n + 1)
        assert np.abs(lengths / net.spacing - 1.0).max() < 1e-12


def test_generators_are_great_circles(sphere_nets):
    """On a sphere the generators lie in the planes y = 0 and x = 0 and node k sits at
    the polar angle 2k asin(s/2R): great circles at constant chord s."""
    net = sphere_nets[20]
    n, s = net.n, net.spacing
    k = np.arange(-n, n + 1)
    theta = 2 * k * math.asin(s / (2 * R))
    gu, gv = net.points[:, n], net.points[n, :]
    np.testing.assert_allclose(gu, np.stack([R * np.sin(theta), 0 * theta, R * np.cos(theta)],
                                            axis=1), atol=1e-11 * R)
    np.testing.assert_allclose(gv, np.stack([0 * theta, R * np.sin(theta), R * np.cos(theta)],
                                            axis=1), atol=1e-11 * R)


@pytest.mark.parametrize("surface", ["sphere", "punch"])
def test_shear_field_symmetry(surface):
    """The shear field has the symmetry of the geometry and of the 0/90 start: γ(−u, v) =
    −γ(u, v), γ(u, −v) = −γ(u, v), γ(v, u) = γ(u, v); zero on the generators."""
    if surface == "sphere":
        net = drape(Sphere(R), (0.0, 0.0, R), 3.0, 12)
    else:
        net = drape(HeightSurface(hemisphere_on_plane(R, 10.0)), (0.0, 0.0, R), 5.0, 16)
    g = net.shear_angles()
    assert net.valid().all() and np.abs(g).max() > 10.0
    atol = 1e-9
    np.testing.assert_allclose(g[::-1, :], -g, atol=atol)
    np.testing.assert_allclose(g[:, ::-1], -g, atol=atol)
    np.testing.assert_allclose(g.T, g, atol=atol)
    np.testing.assert_allclose(g[net.n, :], 0.0, atol=atol)
    np.testing.assert_allclose(g[:, net.n], 0.0, atol=atol)


def test_net_converges_to_the_chebyshev_net(sphere_nets, chebyshev):
    """The discrete net's shear angles converge at second order to the continuous
    Chebyshev net's, which solve ω_uv = −K sin ω with ω = π/2 on the generators: at
    (20, 20) mm (interior) and (40, 40) mm (the corner of the net)."""
    ref_mid, ref_corner = chebyshev[100, 100], chebyshev[200, 200]
    assert 9.0 < ref_mid < 9.3 and 35.0 < ref_corner < 36.5
    err_mid, err_corner = [], []
    for n, net in sorted(sphere_nets.items()):
        g = net.shear_angles()
        err_mid.append(abs(g[n + n // 2, n + n // 2] - ref_mid))
        err_corner.append(abs(g[2 * n, 2 * n] - ref_corner))
    err_mid, err_corner = np.array(err_mid), np.array(err_corner)
    # ratios about 4 per halving of s (second order)
    assert np.all(err_mid[:-1] / err_mid[1:] > 3.5)
    assert np.all(err_corner[:-1] / err_corner[1:] > 3.0)
    assert err_mid[-1] < 1e-3 and err_corner[-1] < 1e-2


def _solid_angle(a, b, c):
    """Solid angle of spherical triangles with unit corner vectors a, b, c (Van Oosterom
    and Strackee 1983)."""
    num = np.abs(np.einsum("...i,...i", a, np.cross(b, c)))
    den = 1 + np.einsum("...i,...i", a, b) + np.einsum("...i,...i", b, c) \
        + np.einsum("...i,...i", c, a)
    return 2 * np.arctan2(num, den)


def test_hazzidakis_corner_angle_is_the_integral_curvature(sphere_nets, chebyshev):
    """Hazzidakis' formula for Chebyshev nets (1879): over the net rectangle [0, a]², the
    integral of K dA is the angle excess, here the corner's shear angle γ(a, a) (the
    generators meet at 90°). On a sphere: area of the net's quadrant / R². The area from
    the net's nodes (cells as pairs of spherical triangles) and the net's corner angle
    converge to the same value as the sine-Gordon solution."""
    errs = []
    for n, net in sorted(sphere_nets.items()):
        p = net.points[n:, n:] / R
        a, b, c, d = p[:-1, :-1], p[1:, :-1], p[1:, 1:], p[:-1, 1:]
        area = math.degrees((_solid_angle(a, b, c) + _solid_angle(a, c, d)).sum())
        errs.append(abs(area - chebyshev[200, 200]))
        assert area == pytest.approx(net.shear_angles()[2 * n, 2 * n], abs=4e-3)
    assert errs[-1] < 5e-3 and errs[0] / errs[-1] > 8


def test_small_shear_is_K_u_v():
    """Near the start γ ≈ K u v (the first term of the Goursat problem), error O(K² u²v²)."""
    net = drape(Sphere(R), (0.0, 0.0, R), 0.25, 8)
    u, v = net.fabric_coordinates()
    g = np.radians(net.shear_angles())
    # sign convention: γ = 90° − angle between the +u and +v yarns; positive for uv > 0
    np.testing.assert_allclose(g, u * v / R ** 2, atol=2 * (2.0 * 2.0 / R ** 2) ** 2 + 1e-7)


def test_shear_angle_at_and_flat_plane():
    """shear_angle_at reproduces the nodes and is NaN outside; a flat plane drapes without
    shear."""
    net = drape(Sphere(R), (0.0, 0.0, R), 2.0, 10)
    g = net.shear_angles()
    u, v = net.fabric_coordinates()
    np.testing.assert_allclose(net.shear_angle_at(u, v), g, atol=1e-12)
    mid = net.shear_angle_at(3.0, 5.0)
    assert min(g[11, 12], g[12, 12], g[11, 13], g[12, 13]) <= mid <= \
        max(g[11, 12], g[12, 12], g[11, 13], g[12, 13])
    assert np.isnan(net.shear_angle_at(25.0, 0.0))
    flat = drape(HeightSurface(lambda x, y: (0.0, 0.0, 0.0)), (0.0, 0.0, 0.0), 1.0, 5)
    np.testing.assert_allclose(flat.shear_angles(), 0.0, atol=1e-12)


def test_punch_surface_is_c1():
    """The hemispherical punch with its fillet: height and slope continuous at the
    sphere–fillet tangent point and at the fillet–plane point."""
    rho = 10.0
    h = hemisphere_on_plane(R, rho)
    rc = math.sqrt((R + rho) ** 2 - rho ** 2)
    rt = rc * R / (R + rho)
    for r in (rt, rc):
        lo, hi = h(r - 1e-9, 0.0), h(r + 1e-9, 0.0)
        assert lo[0] == pytest.approx(hi[0], abs=1e-7)
        assert lo[1] == pytest.approx(hi[1], abs=1e-4)
    assert h(0.0, 0.0)[0] == pytest.approx(R)
    assert h(rc + 5.0, 3.0) == (0.0, 0.0, 0.0)


def test_example_script_quick(tmp_path, capsys):
    """examples/kinematic_drape.py --quick runs, plots, and its coarse nets' rim shear on
    the sphere agrees with the converged value of the fine nets (52.425° at s = 0.5 and
    1 mm, docs/forming.md "Draping") within the coarse nets' discretisation error."""
    import importlib.util
    import os
    path = os.path.join(os.path.dirname(__file__), "..", "examples", "kinematic_drape.py")
    spec = importlib.util.spec_from_file_location("kinematic_drape_example", path)
    mod = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(mod)
    mod.main(["--out", str(tmp_path), "--quick"])
    out = capsys.readouterr().out
    rims = [float(line.split("rim")[1].split("°")[0]) for line in out.splitlines()
            if line.startswith("sphere")]
    assert len(rims) == 2
    assert abs(rims[-1] - 52.425) < 0.01 and abs(rims[0] - 52.425) < 0.02
    assert (tmp_path / "kinematic_drape.png").stat().st_size > 10000
