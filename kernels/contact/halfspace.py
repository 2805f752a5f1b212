r"""Elastic half-space influence coefficients for piecewise-constant tractions on a rectangular grid.

Two quasi-identical bodies (same :math:`G`, :math:`\nu`), so the normal and tangential problems
decouple and only the *combined* (relative) surface displacement of body 1 minus body 2 is needed.
For a traction acting on body 1 and its opposite on body 2, the combined displacements are
(Boussinesq and Cerruti, Johnson 1985, eqs. 3.20 and 3.86, doubled for the two bodies)

.. math::
    u_3 = \frac{1-\nu}{\pi G}\iint \frac{p}{\rho}\,dA, \qquad
    u_1 = \frac{1}{\pi G}\iint\Big[q_1\Big(\frac{1-\nu}{\rho} + \frac{\nu X^2}{\rho^3}\Big)
          + q_2 \frac{\nu X Y}{\rho^3}\Big] dA,

and :math:`u_2` likewise with 1 and 2 (X and Y) exchanged; :math:`X = x-\xi`, :math:`Y = y-\eta`,
:math:`\rho^2 = X^2 + Y^2`, and :math:`(1-\nu)/G = 1/E^*`. For a uniform traction on the rectangle
:math:`|\xi| \le \Delta x/2`, :math:`|\eta| \le \Delta y/2` the integrals are closed form (Love 1929):
with the antiderivatives

.. math::
    \iint \frac{dX\,dY}{\rho} = X\,\mathrm{asinh}\frac{Y}{|X|} + Y\,\mathrm{asinh}\frac{X}{|Y|}, \quad
    \iint \frac{X^2}{\rho^3} = Y\,\mathrm{asinh}\frac{X}{|Y|}, \quad
    \iint \frac{Y^2}{\rho^3} = X\,\mathrm{asinh}\frac{Y}{|X|}, \quad
    \iint \frac{XY}{\rho^3} = -\rho,

evaluated at the four corners with alternating signs. Grid arrays are indexed ``[ix, iy]`` (x first);
the flat element index is ``ix * ny + iy``.

References: A. E. H. Love, Phil. Trans. R. Soc. A 228 (1929) 377-420; K. L. Johnson, *Contact
Mechanics*, CUP 1985, ch. 3; J. J. Kalker, *Three-dimensional elastic bodies in rolling contact*,
Kluwer 1990, ch. 5.
"""

from __future__ import annotations

from dataclasses import dataclass
from functools import cached_property

import numpy as np
import scipy.fft as sfft

from .. import _validate as v


def _x_asinh_y_over_x(X, Y):
    """:math:`X\\,\\mathrm{asinh}(Y/|X|) = X\\ln(Y + \\rho) - X\\ln|X|`, with its limit 0 at X = 0."""
    with np.errstate(divide="ignore", invalid="ignore"):
        out = X * np.arcsinh(Y / np.abs(X))
    return np.where(X == 0.0, 0.0, out)


def _corners(F, X, Y, dx, dy):
    """Rectangle integral from an antiderivative: sum of F at the four corners with signs."""
    hx, hy = 0.5 * dx, 0.5 * dy
    return F(X + hx, Y + hy) - F(X - hx, Y + hy) - F(X + hx, Y - hy) + F(X - hx, Y - hy)


def rect_integrals(X, Y, dx, dy):
    r"""Integrals over a :math:`\Delta x \times \Delta y` rectangle centred at the origin, seen from (X, Y).

    Parameters
    ----------
    X, Y : array_like
        Field point relative to the rectangle centre, m.
    dx, dy : float
        Rectangle sides, m.

    Returns
    -------
    I_r, I_xx, I_yy, I_xy : ndarray
        :math:`\iint \rho^{-1}`, :math:`\iint X^2\rho^{-3}`, :math:`\iint Y^2\rho^{-3}`,
        :math:`\iint XY\rho^{-3}` over the rectangle (m, m, m, m).
    """
    X = np.asarray(X, float)
    Y = np.asarray(Y, float)
    a = _corners(lambda x, y: _x_asinh_y_over_x(x, y), X, Y, dx, dy)   # iint Y^2/rho^3
    b = _corners(lambda x, y: _x_asinh_y_over_x(y, x), X, Y, dx, dy)   # iint X^2/rho^3
    c = _corners(lambda x, y: -np.hypot(x, y), X, Y, dx, dy)
    return a + b, b, a, c


def _strang(K, nx, ny):
    """Kernel (2nx-1, 2ny-1) of offsets -(n-1)..(n-1) wrapped onto the periodic nx x ny grid (Strang)."""
    def weights(n):
        o = np.abs(np.arange(-(n - 1), n))
        return np.where(2 * o < n, 1.0, np.where(2 * o == n, 0.5, 0.0))

    c = np.zeros((nx, ny))
    ix = np.arange(-(nx - 1), nx) % nx
    iy = np.arange(-(ny - 1), ny) % ny
    np.add.at(c, np.ix_(ix, iy), K * np.outer(weights(nx), weights(ny)))
    return c


@dataclass(frozen=True, eq=False)
class Kernel:
    """Toeplitz influence kernel of one displacement/traction pair on an ``nx x ny`` grid.

    ``K[i, j]`` is the displacement at offset ``(i - nx + 1, j - ny + 1)`` elements from a unit
    traction (1 Pa) on one element, m/Pa. Use :meth:`apply` (FFT, any size) or :meth:`dense`.
    """

    K: np.ndarray
    nx: int
    ny: int

    @cached_property
    def _fft(self):
        # circulant embedding of size (2nx, 2ny): offset o -> index o mod 2n, index n stays 0
        nx, ny = self.nx, self.ny
        c = np.zeros((2 * nx, 2 * ny))
        ix = np.arange(-(nx - 1), nx) % (2 * nx)
        iy = np.arange(-(ny - 1), ny) % (2 * ny)
        c[np.ix_(ix, iy)] = self.K
        return sfft.rfft2(c, workers=1)

    def apply(self, p: np.ndarray) -> np.ndarray:
        """Displacement ``u[i, j] = sum_kl K(i-k, j-l) p[k, l]`` for a traction field (nx, ny), by FFT.

        Pruned: the y-transforms run over the nx rows of p only (the padding rows are zero) and back
        over the nx rows that are read (a quarter fewer transforms than the full 2nx x 2ny grid).
        """
        nx, ny = self.nx, self.ny
        P = sfft.fft(sfft.rfft(p, n=2 * ny, axis=1, workers=1), n=2 * nx, axis=0, overwrite_x=True, workers=1)
        P *= self._fft
        U = sfft.ifft(P, axis=0, overwrite_x=True, workers=1)[:nx]
        return sfft.irfft(U, n=2 * ny, axis=1, workers=1)[:, :ny]

    @cached_property
    def circulant(self) -> np.ndarray:
        r"""Spectrum (``rfft2``, shape (nx, ny//2 + 1)) of Strang's circulant approximation on the grid.

        The kernel wrapped onto the periodic ``nx x ny`` grid, offsets :math:`|o| < n/2` kept, the
        offset :math:`\pm n/2` of an even n shared half and half (so an even or odd kernel keeps a real
        spectrum). Its inverse is the FFT preconditioner of Vollebregt (J. Comput. Phys. 257, 2014,
        333-351) for conjugate gradients on the influence matrix.
        """
        return sfft.rfft2(_strang(self.K, self.nx, self.ny), workers=1)

    def precondition(self, r: np.ndarray) -> np.ndarray:
        """Inverse of the :attr:`circulant` applied to a field (nx, ny): the FFT preconditioner."""
        return sfft.irfft2(sfft.rfft2(r, workers=1) / self.circulant, s=(self.nx, self.ny), workers=1)

    def dense(self) -> np.ndarray:
        """The full (nx*ny, nx*ny) influence matrix, flat index ``ix * ny + iy``."""
        nx, ny = self.nx, self.ny
        ix = np.repeat(np.arange(nx), ny)
        iy = np.tile(np.arange(ny), nx)
        return self.K[ix[:, None] - ix[None, :] + nx - 1, iy[:, None] - iy[None, :] + ny - 1]


@dataclass(frozen=True, eq=False)
class HalfSpace:
    r"""Influence kernels of two quasi-identical half-spaces on a uniform rectangular grid.

    Parameters
    ----------
    G : float
        Shear modulus, Pa.
    nu : float
        Poisson's ratio, [0, 0.5).
    dx, dy : float
        Element sides, m.
    nx, ny : int
        Number of elements in x (rolling) and y (lateral).

    Attributes (cached)
    -------------------
    normal : Kernel
        :math:`u_3` per unit pressure, :math:`(1-\nu) I_r / (\pi G)`.
    xx, yy, xy : Kernel
        Tangential kernels :math:`[(1-\nu) I_r + \nu I_{xx}]/(\pi G)` etc.
    """

    G: float
    nu: float
    dx: float
    dy: float
    nx: int
    ny: int

    def __post_init__(self):
        v.positive("HalfSpace.G", self.G)
        v.real("HalfSpace.nu", self.nu, lo=0.0, hi=0.5, hi_open=True)
        v.positive("HalfSpace.dx", self.dx)
        v.positive("HalfSpace.dy", self.dy)
        v.integer("HalfSpace.nx", self.nx, lo=1)
        v.integer("HalfSpace.ny", self.ny, lo=1)

    @cached_property
    def _integrals(self):
        ox = np.arange(-(self.nx - 1), self.nx) * self.dx
        oy = np.arange(-(self.ny - 1), self.ny) * self.dy
        X, Y = np.meshgrid(ox, oy, indexing="ij")
        return rect_integrals(X, Y, self.dx, self.dy)

    def _kernel(self, K):
        return Kernel(K / (np.pi * self.G), self.nx, self.ny)

    @cached_property
    def normal(self) -> Kernel:
        return self._kernel((1.0 - self.nu) * self._integrals[0])

    @cached_property
    def xx(self) -> Kernel:
        Ir, Ixx, _, _ = self._integrals
        return self._kernel((1.0 - self.nu) * Ir + self.nu * Ixx)

    @cached_property
    def yy(self) -> Kernel:
        Ir, _, Iyy, _ = self._integrals
        return self._kernel((1.0 - self.nu) * Ir + self.nu * Iyy)

    @cached_property
    def xy(self) -> Kernel:
        return self._kernel(self.nu * self._integrals[3])

    def apply_tangential(self, q: np.ndarray) -> np.ndarray:
        """Tangential displacement (2, nx, ny) from tangential tractions (2, nx, ny), by FFT."""
        nx, ny = self.nx, self.ny
        # pruned as Kernel.apply: y-transforms of the nx rows that are non-zero / read only
        Q = sfft.fft(sfft.rfft(q, n=2 * ny, axis=2, workers=1), n=2 * nx, axis=1, overwrite_x=True, workers=1)
        U = np.stack([self.xx._fft * Q[0] + self.xy._fft * Q[1], self.xy._fft * Q[0] + self.yy._fft * Q[1]])
        U = sfft.ifft(U, axis=1, overwrite_x=True, workers=1)[:, :nx]
        return sfft.irfft(U, n=2 * ny, axis=2, workers=1)[:, :, :ny]

    @cached_property
    def _tangential_circulant_inverse(self):
        # per wave number the inverse of the symmetric 2x2 symbol [[xx, xy], [xy, yy]] (all real)
        xx, xy, yy = (k.circulant.real for k in (self.xx, self.xy, self.yy))
        det = xx * yy - xy * xy
        if det.min() <= 0.0 or xx.min() <= 0.0:
            raise ValueError("HalfSpace: Strang circulant of the tangential kernels is not positive definite")
        return yy / det, -xy / det, xx / det

    def precondition_tangential(self, r: np.ndarray) -> np.ndarray:
        """Inverse of the tangential Strang circulant applied to a field (2, nx, ny) (FFT preconditioner)."""
        ixx, ixy, iyy = self._tangential_circulant_inverse
        R = sfft.rfft2(r, axes=(1, 2), workers=1)
        r0 = R[0].copy()
        R[0] *= ixx
        R[0] += ixy * R[1]
        R[1] *= iyy
        R[1] += ixy * r0
        return sfft.irfft2(R, s=(self.nx, self.ny), axes=(1, 2), workers=1)

    @cached_property
    def _tangential_fft(self):
        return self.xx._fft, self.xy._fft, self.yy._fft

    def tangential_on(self, idx: np.ndarray):
        """Products restricted to the elements ``idx`` (flat ``ix * ny + iy``), by FFT.

        Returns ``(apply, precondition)``: ``apply(t)`` is the tangential displacement (2, m) of
        tractions t (2, m) on those elements; ``precondition(r)`` the Strang-circulant inverse
        (:meth:`precondition_tangential`) of r (2, m) on those elements, read back on them. Buffers are
        kept between calls (one pair of FFTs per call, no padding copies).
        """
        nx, ny = self.nx, self.ny
        ix, iy = np.divmod(np.asarray(idx), ny)
        padded = np.zeros((2, 2 * nx, 2 * ny))
        pflat = padded.reshape(2, -1)
        pidx = ix * (2 * ny) + iy
        kxx, kxy, kyy = self._tangential_fft
        grid = np.zeros((2, nx, ny))
        gflat = grid.reshape(2, -1)
        shape = (2 * nx, 2 * ny)

        def apply(t):
            pflat[:, pidx] = t
            Q = sfft.rfft2(padded, axes=(1, 2), workers=1)
            pflat[:, pidx] = 0.0
            q0 = Q[0].copy()
            Q[0] *= kxx
            Q[0] += kxy * Q[1]
            Q[1] *= kyy
            Q[1] += kxy * q0
            return sfft.irfft2(Q, s=shape, axes=(1, 2), workers=1).reshape(2, -1)[:, pidx]

        def precondition(r):
            gflat[:, idx] = r
            return self.precondition_tangential(grid).reshape(2, -1)[:, idx]

        return apply, precondition

    def dense_tangential(self) -> np.ndarray:
        """(2n, 2n) tangential influence matrix, unknowns ordered ``[q1 (n), q2 (n)]``."""
        xy = self.xy.dense()
        return np.block([[self.xx.dense(), xy], [xy, self.yy.dense()]])
