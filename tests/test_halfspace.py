"""Half-space influence coefficients: closed forms against quadrature, FFT against dense, invariants."""

import numpy as np
import pytest
from scipy.integrate import dblquad

from kernels.contact.halfspace import HalfSpace, rect_integrals

G, NU = 207e9 / 2.6, 0.3


@pytest.mark.parametrize("X, Y", [(0.0, 0.0), (0.3e-3, 0.2e-3), (2e-3, -1.5e-3), (-0.7e-3, 0.0), (0.5e-3, 0.5e-3)])
def test_rect_integrals_match_quadrature(X, Y):
    dx, dy = 1e-3, 0.6e-3
    got = rect_integrals(X, Y, dx, dy)
    kernels = (lambda a, b: 1 / np.hypot(a, b), lambda a, b: a * a / np.hypot(a, b) ** 3,
               lambda a, b: b * b / np.hypot(a, b) ** 3, lambda a, b: a * b / np.hypot(a, b) ** 3)
    # split at the field point so the integrable singularity sits on a sub-rectangle corner
    xs = sorted({-dx / 2, dx / 2, min(max(X, -dx / 2), dx / 2)})
    ys = sorted({-dy / 2, dy / 2, min(max(Y, -dy / 2), dy / 2)})
    for k, f in enumerate(kernels):
        ref = sum(dblquad(lambda e, x: f(X - x, Y - e), x0, x1, y0, y1, epsabs=1e-13, epsrel=1e-10)[0]
                  for x0, x1 in zip(xs[:-1], xs[1:]) for y0, y1 in zip(ys[:-1], ys[1:]) if x1 > x0 and y1 > y0)
        assert got[k] == pytest.approx(ref, rel=1e-6, abs=1e-12)


def test_far_field_is_point_load():
    """Far away a uniformly loaded element acts like a point load: u3 = (1-nu)/(pi G) * dA / r."""
    hs = HalfSpace(G, NU, 1e-3, 1e-3, 60, 3)
    r = 59e-3
    assert hs.normal.K[-1, 2] == pytest.approx((1 - NU) / (np.pi * G) * 1e-6 / r, rel=1e-4)
    # Cerruti along the load direction: ((1-nu) + nu) / r; across it: (1-nu) / r
    assert hs.xx.K[-1, 2] == pytest.approx(1 / (np.pi * G) * 1e-6 / r, rel=1e-4)
    assert hs.yy.K[-1, 2] == pytest.approx((1 - NU) / (np.pi * G) * 1e-6 / r, rel=1e-4)


def test_fft_product_equals_dense_matrix():
    rng = np.random.default_rng(1)
    hs = HalfSpace(G, NU, 0.5e-3, 0.4e-3, 7, 5)
    p = rng.standard_normal((7, 5))
    q = rng.standard_normal((2, 7, 5))
    np.testing.assert_allclose(hs.normal.apply(p).ravel(), hs.normal.dense() @ p.ravel(), rtol=1e-12,
                               atol=1e-12 * np.abs(hs.normal.K).max())
    np.testing.assert_allclose(hs.apply_tangential(q).reshape(-1), hs.dense_tangential() @ q.reshape(-1),
                               rtol=1e-12, atol=1e-12 * np.abs(hs.xx.K).max())


def test_influence_matrices_symmetric_positive_definite():
    """Elastic energy is positive: C = C^T > 0 (normal and coupled tangential)."""
    hs = HalfSpace(G, NU, 0.5e-3, 0.5e-3, 8, 6)
    for C in (hs.normal.dense(), hs.dense_tangential()):
        np.testing.assert_allclose(C, C.T, rtol=0, atol=1e-14 * np.abs(C).max())
        assert np.linalg.eigvalsh(C).min() > 0


def test_normal_equals_tangential_across_at_nu_zero():
    """nu = 0: Cerruti's u_x for q_x has the extra term nu X^2/rho^3 only, so xx = normal exactly."""
    hs = HalfSpace(G, 0.0, 0.5e-3, 0.5e-3, 5, 5)
    np.testing.assert_allclose(hs.xx.K, hs.normal.K, rtol=1e-14)
    assert np.abs(hs.xy.K).max() == 0.0


@pytest.mark.parametrize("field, kwargs", [
    ("HalfSpace.G", dict(G=-1.0)), ("HalfSpace.nu", dict(nu=0.5)), ("HalfSpace.dx", dict(dx=0.0)),
    ("HalfSpace.dy", dict(dy=np.nan)), ("HalfSpace.nx", dict(nx=0)), ("HalfSpace.ny", dict(ny=2.5)),
])
def test_bad_input(field, kwargs):
    args = dict(G=G, nu=NU, dx=1e-3, dy=1e-3, nx=4, ny=4)
    args.update(kwargs)
    with pytest.raises(ValueError, match=field.replace(".", r"\.")):
        HalfSpace(**args)
