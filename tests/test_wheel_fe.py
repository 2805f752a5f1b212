"""Axisymmetric FE wheel: element formulation against analytic 3D and thin-plate references, the
eigensolver, and the default 780 mm wheel (kernels.dynamics.wheel_profile, kernels.dynamics.wheel_fe)."""

import json
import math

import numpy as np
import pytest
import scipy.sparse.linalg as spla
from scipy.linalg import eigh
from scipy.optimize import brentq
from scipy.special import iv, ivp, jv, jvp, kv, kvp, yv, yvp

from kernels.params import Material
from kernels.dynamics.wheel_fe import (DEFAULT_DAMPING, DEFAULT_MODES_PATH, KINDS, assemble, default_wheel, free_dofs,
                              solve_modes, wheel_fe, wheel_modes)
from kernels.dynamics.wheel_polygon import PolygonProfile
from kernels.dynamics.wheel_profile import WheelProfile, rectangle_mesh
from kernels.dynamics.wheel_section import WheelSection

STEEL = Material()


def _bracket_roots(fun, grid):
    """All sign changes of ``fun`` on ``grid``, refined with brentq."""
    val = np.array([fun(x) for x in grid])
    idx = np.flatnonzero(np.sign(val[:-1]) != np.sign(val[1:]))
    return np.array([brentq(fun, grid[i], grid[i + 1], xtol=1e-14) for i in idx])


# ---------------------------------------------------------------- references
def kirchhoff_clamped_free(n, ratio, nu, lam_max=12.0):
    r"""Roots :math:`\lambda = k b` of the thin annular plate, clamped at r = a, free at r = b.

    :math:`W = A J_n + B Y_n + C I_n + D K_n` (argument kr); at a: W = W' = 0; at b:
    :math:`M_r \propto W'' + \nu(W'/r - n^2W/r^2) = 0` and Kirchhoff shear
    :math:`V_r \propto (\nabla^2 W)' - (1-\nu) n^2 (W'/r^2 - W/r^3) = 0` (Leissa, Vibration of Plates,
    NASA SP-160, 1969, Sec. 2.2). Radii scaled by b.
    """
    def det(k):
        def basis(r):
            x = k * r
            rows = []
            for f, fp, s in ((jv, jvp, -1), (yv, yvp, -1), (iv, ivp, 1), (kv, kvp, 1)):
                W, Wp = f(n, x), k * fp(n, x)
                # W'' from Bessel's (s = -1) or the modified Bessel (s = +1) equation
                if s < 0:
                    Wpp = k * k * (-fp(n, x) / x - (1 - n * n / x ** 2) * f(n, x))
                else:
                    Wpp = k * k * (-fp(n, x) / x + (1 + n * n / x ** 2) * f(n, x))
                rows.append((W, Wp, Wpp, s * k ** 3 * fp(n, x)))
            return np.array(rows).T
        ca, cb = basis(ratio), basis(1.0)
        A = np.array([ca[0], ca[1], cb[2] + nu * (cb[1] - n * n * cb[0]),
                      cb[3] - (1 - nu) * n * n * (cb[1] - cb[0])])
        return np.linalg.det(A / np.abs(A).max(axis=0))

    return _bracket_roots(det, np.linspace(0.05, lam_max, 3000))


def williams_exponent(nu):
    r"""Strain singularity exponent at a clamped/free 90-degree corner in plane strain (Williams 1952):
    :math:`\kappa\sin^2(\lambda\pi/2) = (1+\kappa)^2/4 - \lambda^2`, :math:`\kappa = 3 - 4\nu`."""
    kap = 3 - 4 * nu
    return brentq(lambda x: kap * math.sin(x * math.pi / 2) ** 2 - (1 + kap) ** 2 / 4 + x * x, 0.3, 0.99)


# ---------------------------------------------------------------- element and assembly
def _ring(nr=2, nz=2, a=0.2, b=0.3, z0=0.0, z1=0.05):
    return rectangle_mesh(a, b, z0, z1, nr, nz)


@pytest.mark.parametrize("n, field, translation", [
    (0, lambda r, z: (0 * r, 0 * r, 1 + 0 * r), True),        # axial translation
    (0, lambda r, z: (0 * r, r, 0 * r), False),               # rotation about the axle
    (1, lambda r, z: (1 + 0 * r, -1 + 0 * r, 0 * r), True),   # lateral translation
    (1, lambda r, z: (z, -z, -r), False),                     # tilt about a diameter
])
def test_rigid_body_fields_have_no_strain_energy_and_the_3d_mass(n, field, translation):
    mesh = _ring()
    K, M = assemble(mesh, STEEL, n)
    r, z = mesh.nodes.T
    U = np.column_stack(field(r, z)).ravel()
    assert np.linalg.norm(K @ U) < 1e-12 * spla.norm(K) * np.linalg.norm(U)
    if translation:  # a rigid translation carries the whole 3D mass (mind c_n = pi or 2 pi)
        assert U @ M @ U == pytest.approx(STEEL.rho * math.pi * (0.3 ** 2 - 0.2 ** 2) * 0.05, rel=1e-12)


def test_non_rigid_field_has_positive_energy():
    mesh = _ring()
    K, _ = assemble(mesh, STEEL, 2)
    U = np.column_stack([np.ones(mesh.n_nodes), -np.ones(mesh.n_nodes), np.zeros(mesh.n_nodes)]).ravel()
    assert U @ K @ U > 1e3


def test_ring_diametral_point_loads_against_thin_ring_theory():
    """Two opposite radial forces P on a thin ring: diameter change (pi/4 - 2/pi) P R^3 / (E I)
    (Timoshenko, Strength of Materials I, Sec. 84). Fourier sum of the harmonic solutions; checks the
    circumferential weights pi / 2 pi against an independent 3D result."""
    R, t, P = 1.0, 0.02, 1.0
    mesh = rectangle_mesh(R - t / 2, R + t / 2, -t / 2, t / 2, 2, 2)
    node = mesh.where(r=R + t / 2, z=0.0)[0]
    dD = 0.0
    for n in range(0, 41, 2):  # odd harmonics cancel for a diametral pair
        K, _ = assemble(mesh, STEEL, n)
        fixed = [] if n else [([0], (1, 2))]  # n = 0: remove the axial and torsional rigid modes
        free = free_dofs(mesh, fixed)
        F = np.zeros(K.shape[0])
        F[3 * node] = -2 * P  # inward, from both forces: P (1 + cos n pi)
        U = np.zeros_like(F)
        U[free] = spla.spsolve(K[free][:, free].tocsc(), F[free])
        dD += 2 * U[3 * node]
    EI = STEEL.E * t ** 4 / 12
    assert -dD == pytest.approx((math.pi / 4 - 2 / math.pi) * P * R ** 3 / EI, rel=5e-3)


def test_mirror_symmetric_section_has_no_lateral_vertical_coupling():
    """A section symmetric about z = 0 has modes either even or odd in z: u_r u_z = 0 on z = 0."""
    mesh = rectangle_mesh(0.2, 0.4, -0.02, 0.02, 6, 2)
    free = free_dofs(mesh, [(mesh.groups["inner"], (0, 1, 2))])
    node = mesh.where(r=0.4, z=0.0)[0]
    for n in (0, 2, 5):
        K, M = assemble(mesh, STEEL, n)
        _, phi = solve_modes(K, M, free, 20000.0)
        ur, uz = phi[3 * node], phi[3 * node + 2]
        assert phi.shape[1] >= 4
        assert np.max(np.abs(ur * uz)) < 1e-10 * np.max(ur ** 2 + uz ** 2)


# ---------------------------------------------------------------- eigensolver
def test_modes_are_orthonormal_to_round_off():
    fe_mesh = WheelProfile().mesh(0.011)
    free = free_dofs(fe_mesh, [(fe_mesh.groups["bore"], (0, 1, 2))])
    K, M = assemble(fe_mesh, STEEL, 3)
    f, phi = solve_modes(K, M, free, 8000.0)
    w2 = (2 * math.pi * f) ** 2
    assert len(f) >= 5
    assert np.max(np.abs(phi.T @ M @ phi - np.eye(len(f)))) < 1e-12
    assert np.max(np.abs(phi.T @ K @ phi - np.diag(w2))) < 1e-12 * w2.max()


def test_shift_invert_finds_every_mode_below_f_max():
    mesh = rectangle_mesh(0.1, 0.3, -0.01, 0.01, 8, 2)
    free = free_dofs(mesh, [(mesh.groups["inner"], (0, 1, 2))])
    K, M = assemble(mesh, STEEL, 2)
    f, _ = solve_modes(K, M, free, 20000.0, k0=4)  # forces the k-doubling path
    lam = eigh(K[free][:, free].toarray(), M[free][:, free].toarray(), eigvals_only=True)
    f_dense = np.sqrt(lam[lam <= (2 * math.pi * 20000.0) ** 2]) / (2 * math.pi)
    assert len(f) == len(f_dense) > 8
    np.testing.assert_allclose(f, f_dense, rtol=1e-9)


# ---------------------------------------------------------------- thin annular plate
PLATE = dict(a=0.1, b=0.3, h=0.002)


def _plate_frequencies(n, nr, count=2):
    a, b, h = PLATE["a"], PLATE["b"], PLATE["h"]
    mesh = rectangle_mesh(a, b, -h / 2, h / 2, nr, 2)
    K, M = assemble(mesh, STEEL, n)
    f, _ = solve_modes(K, M, free_dofs(mesh, [(mesh.groups["inner"], (0, 1, 2))]), 500.0)
    return f[:count]


def _plate_reference(n, count=2):
    a, b, h = PLATE["a"], PLATE["b"], PLATE["h"]
    D = STEEL.E * h ** 3 / (12 * (1 - STEEL.nu ** 2))
    lam = kirchhoff_clamped_free(n, a / b, STEEL.nu)[:count]
    return lam ** 2 / b ** 2 * math.sqrt(D / (STEEL.rho * h)) / (2 * math.pi)


@pytest.mark.parametrize("n", [0, 1, 2, 3])
def test_annular_plate_converges_to_thin_plate_theory(n):
    ref = _plate_reference(n)
    meshes = (6, 12, 24)
    err = np.array([np.abs(_plate_frequencies(n, nr) / ref - 1) for nr in meshes])  # (mesh, mode)
    # fine mesh: both modes within 2 % of Kirchhoff theory
    assert np.all(err[-1] < 0.02), err[-1]
    # error falls with refinement; rate fitted over the three meshes, fundamental mode; the clamped/free
    # corner singularity of 3D elasticity limits it to 2 lambda = 1.42 (lambda: Williams exponent)
    assert np.all(np.diff(err[:, 0]) < 0)
    rate = np.polyfit(np.log(1.0 / np.array(meshes)), np.log(err[:, 0]), 1)[0]
    assert rate > 0.85 * 2 * williams_exponent(STEEL.nu), rate


def _kirchhoff(n, a, b, h):
    """Lowest Kirchhoff frequency (Hz) of the annular plate clamped at r = b, free at r = a (a > b), steel."""
    D = STEEL.E * h ** 3 / (12 * (1 - STEEL.nu ** 2))
    lam = kirchhoff_clamped_free(n, b / a, STEEL.nu)[0]
    return lam ** 2 / a ** 2 * math.sqrt(D / (STEEL.rho * h)) / (2 * math.pi)


@pytest.mark.slow
def test_a_plate_polygon_follows_plate_theory():
    """A flat annular disc (a = 390, b = 100 mm) given as a polygon and clamped at its bore: its lowest
    axial modes with n = 0..4 nodal diameters are Kirchhoff's within 0.5 % at h = 8 mm (measured 0.07-0.4 %),
    and doubling the thickness doubles them as plate theory says (f ~ h): within 1.5 % at h = 16 mm, where
    shear and rotary inertia, absent from Kirchhoff's plate, lower the FE frequencies by 0.1-0.9 %."""
    a, b = 0.39, 0.10
    fe_f = {}
    for h, tol in ((0.008, 5e-3), (0.016, 1.5e-2)):
        disc = WheelSection(profile=PolygonProfile((b, a, a, b, b), (-h / 2, -h / 2, h / 2, h / 2, -h / 2),
                                                   a, (-h / 2, h / 2), b),
                            element_size=h / 2, f_max=1000.0)
        fe = disc.fe()
        for n in range(5):
            f = float(fe.frequency_hz[(fe.n == n) & (fe.kind == KINDS.index("axial"))].min())
            assert f == pytest.approx(_kirchhoff(n, a, b, h), rel=tol), (h, n)
            fe_f[h, n] = f
    ratio = np.array([fe_f[0.016, n] / fe_f[0.008, n] for n in range(5)])
    assert np.all((ratio > 1.97) & (ratio < 2.0))


# ---------------------------------------------------------------- thick ring, n = 0, exact 3D solutions
def test_thick_ring_radial_modes_plane_strain():
    """Faces z = 0, L sliding (u_z = 0), no torsion: u_r = A J1(kr) + B Y1(kr) is exact 3D,
    k = w sqrt(rho / (lam + 2 mu)), free r = a, b: (lam + 2 mu) u' + lam u / r = 0."""
    a, b, L = 0.2, 0.3, 0.03
    mesh = rectangle_mesh(a, b, 0.0, L, 10, 3)
    G, nu = STEEL.G, STEEL.nu
    lam_ = 2 * G * nu / (1 - 2 * nu)
    c = math.sqrt((lam_ + 2 * G) / STEEL.rho)

    def det(k):
        def row(r):
            return [(lam_ + 2 * G) * k * fp(1, k * r) + lam_ * f(1, k * r) / r for f, fp in ((jv, jvp), (yv, yvp))]
        return np.linalg.det(np.array([row(a), row(b)]))

    f_ref = _bracket_roots(det, np.linspace(1.0, 120.0, 4000))[:2] * c / (2 * math.pi)
    K, M = assemble(mesh, STEEL, 0)
    fixed = [(np.concatenate([mesh.groups["bottom"], mesh.groups["top"]]), 2), (np.arange(mesh.n_nodes), 1)]
    f, phi = solve_modes(K, M, free_dofs(mesh, fixed), 1.05 * f_ref[1])
    np.testing.assert_allclose(f[:2], f_ref, rtol=2e-4)
    assert f[0] == pytest.approx(math.sqrt(STEEL.E / (STEEL.rho * (1 - nu ** 2))) / (2 * math.pi * 0.25), rel=0.05)


def test_thick_ring_torsional_spectrum_exact():
    """Free ring, n = 0 torsion: u_theta = [A J1(kr) + B Y1(kr)] cos(m pi z / L) is exact, with
    tau_r_theta = 0 at r = a, b: J2(ka) Y2(kb) = J2(kb) Y2(ka) (or k = 0, u = r); w^2 = c_s^2 (k^2 + (m pi/L)^2)."""
    a, b, L = 0.2, 0.3, 0.05
    mesh = rectangle_mesh(a, b, 0.0, L, 10, 5)
    cs = math.sqrt(STEEL.G / STEEL.rho)
    kr = _bracket_roots(lambda k: jv(2, k * a) * yv(2, k * b) - jv(2, k * b) * yv(2, k * a),
                        np.linspace(1.0, 150.0, 4000))
    f_max = 50e3
    f_ref = np.sort([cs * math.hypot(k, m * math.pi / L) / (2 * math.pi)
                     for k in np.concatenate([[0.0], kr]) for m in range(6)])
    f_ref = f_ref[f_ref < f_max]
    K, M = assemble(mesh, STEEL, 0)
    f, _ = solve_modes(K, M, free_dofs(mesh, [(np.arange(mesh.n_nodes), (0, 2))]), f_max)
    assert len(f) == len(f_ref) >= 5
    assert f[0] < 1.0  # rigid rotation
    np.testing.assert_allclose(f[1:], f_ref[1:], rtol=1e-3)


# ---------------------------------------------------------------- default wheel
def _sym(fe):
    return fe.contact_shapes(0.0)[1]


@pytest.fixture(scope="module")
def fe():
    return wheel_fe()


def test_default_wheel_has_axial_modes_n2_to_6_with_coupling(fe):
    found = []
    for n in range(2, 7):
        sel = (fe.n == n) & (fe.kind == KINDS.index("axial")) & (fe.circles == 0)
        assert np.count_nonzero(sel) == 1, n
        found.append(fe.frequency_hz[sel][0])
    assert np.all(np.diff(found) > 0) and found[-1] < 6000.0
    ns, sym, phi = fe.contact_shapes(0.0)
    f = np.repeat(fe.frequency_hz, np.where(fe.n == 0, 1, 2))
    kind = np.repeat(fe.kind, np.where(fe.n == 0, 1, 2))
    for n, fn in zip(range(2, 7), found):
        row = np.flatnonzero((ns == n) & (sym == "cos") & (f == fn))[0]
        assert abs(phi[row, 1]) > 3 * abs(phi[row, 2])  # axial mode: mostly lateral at the tread
        if n <= 5:  # n = 6: the coupling changes sign near n = 6 at this contact position (measured 0.002)
            assert abs(phi[row, 2]) > 0.05 * abs(phi[row, 1]), (n, phi[row])
    # the static cross-flexibility of the asymmetric section is not small
    w2 = (2 * math.pi * f) ** 2
    C = np.einsum("m,mi,mj->ij", 1 / w2, phi, phi)
    assert abs(C[1, 2]) > 0.1 * math.sqrt(C[1, 1] * C[2, 2])
    assert np.all(phi[sym == "sin", 1:] == 0) and np.all(phi[(sym == "cos") & (ns > 0), 0] == 0)
    assert set(kind) == {0, 1, 2}


def test_wheel_modes_matches_fe_and_damping_default(fe):
    w = wheel_modes()
    assert w.n_modes == np.sum(np.where(fe.n == 0, 1, 2))
    assert w.frequency_hz.max() <= 6000.0 and w.frequency_hz.min() > 100.0
    ns, _, _ = fe.contact_shapes(0.0)
    np.testing.assert_array_equal(w.damping_ratio, np.asarray(DEFAULT_DAMPING)[np.minimum(ns, 2)])
    # 3D normalisation at the tread: an axial (n >= 2, no nodal circle) mode moves the rim almost
    # rigidly, so its apparent lateral mass 1 / phi_2^2 is close to half the rim mass (cos^2 averages 1/2)
    p = fe.profile
    rim = p.rim_width * (p.rolling_radius ** 2 - p.rim_inner_radius ** 2) / 2
    flange = 0.5 * (p.flange_root_width + p.flange_tip_width) * p.flange_height * (p.rolling_radius + 0.014)
    m_rim = STEEL.rho * 2 * math.pi * (rim + flange)
    axial0 = (ns >= 2) & (np.repeat(fe.kind, np.where(fe.n == 0, 1, 2)) == 2) \
        & (np.repeat(fe.circles, np.where(fe.n == 0, 1, 2)) == 0) & (_sym(fe) == "cos")
    m_app = 1 / w.shape[axial0, 1] ** 2
    assert len(m_app) >= 5
    assert np.all((m_app > 0.6 * m_rim / 2) & (m_app < 1.4 * m_rim / 2)), (m_app, m_rim)


def test_contact_offset_moves_coupling(fe):
    _, _, p0 = fe.contact_shapes(0.0)
    _, _, p1 = fe.contact_shapes(0.02)
    assert np.max(np.abs(p1 - p0)) > 1e-3  # the lateral shape varies across the tread (rim rotation)
    assert np.max(np.abs(p1[:, 2] - p0[:, 2])) > 1e-3


def test_default_file_is_generated_and_loads(fe):
    w = default_wheel()
    fresh = wheel_modes()
    np.testing.assert_allclose(w.frequency_hz, fresh.frequency_hz, rtol=1e-9)
    # mode signs are arbitrary: compare sign-free products
    prod = np.einsum("mi,mj->mij", w.shape, w.shape)
    prod_fresh = np.einsum("mi,mj->mij", fresh.shape, fresh.shape)
    np.testing.assert_allclose(prod, prod_fresh, atol=1e-9 * np.abs(prod).max())
    with np.load(DEFAULT_MODES_PATH) as d:
        assert len(json.loads(str(d["mode_n"]))) == w.n_modes
        assert "clamped" in str(d["boundary_condition"])


@pytest.mark.slow
def test_default_mesh_is_converged():
    """Doubling the element size changes no frequency below 6 kHz by more than 1.5 % (measured 0.9 %);
    with the measured convergence rate ~1.5 the default mesh is then within ~0.5 % of converged."""
    coarse, fine = wheel_fe(element_size=0.011), wheel_fe()
    assert coarse.n.max() == fine.n.max()
    for n in range(fine.n.max() + 1):
        a, b = coarse.frequency_hz[coarse.n == n], fine.frequency_hz[fine.n == n]
        k = min(len(a), len(b))
        assert k >= 2 and np.all(np.abs(a[:k] / b[:k] - 1) < 0.015), n


# ---------------------------------------------------------------- bad input
@pytest.mark.parametrize("field, value", [
    ("web_thickness_rim", -0.01), ("web_thickness_hub", 0.0), ("rim_thickness", -0.05),
    ("flange_height", -0.001), ("bore_radius", -0.1), ("hub_radius", 0.05), ("web_z_rim", 0.06),
])
def test_bad_profile_is_rejected(field, value):
    with pytest.raises(ValueError, match=f"WheelProfile.{field}"):
        WheelProfile(**{field: value})


@pytest.mark.parametrize("kwargs, name", [
    (dict(contact_offset=0.05), "contact_offset"), (dict(contact_offset=-0.07), "contact_offset"),
    (dict(f_max=-1.0), "f_max"), (dict(n_max=-1), "n_max"), (dict(damping=1.5), "damping"),
    (dict(damping=(1e-3, -1e-2, 1e-4)), "damping"), (dict(element_size=0.5), "element_size"),
])
def test_bad_wheel_modes_input_is_rejected(kwargs, name):
    with pytest.raises(ValueError, match=name):
        wheel_modes(**kwargs)
