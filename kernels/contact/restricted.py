r"""The tangential influence matrix and its FFT preconditioner restricted to a contact set (TANG's products).

On the m contact elements ``idx`` of an ``nx x ny`` grid TANG needs three products (issue 26):

* the exact slip :math:`C t` (float64), which decides convergence;
* a fast, approximate :math:`\tilde C t` for the Krylov iterations of a Newton step (inexact Newton:
  its relative error, about 1e-7 in float32, is far below the inner tolerance, 1e-2 .. 1e-6, and the
  exact residual of the next Newton step corrects it);
* the FFT preconditioner :math:`P^{-1} r`, the inverse of Strang's circulant approximation
  :math:`P` of C on the periodic grid (block-circulant with circulant blocks, "BCCB"), restricted to
  the set (Vollebregt, J. Comput. Phys. 257 (2014) 333-351; his CONTACT's TangCG uses the same idea,
  github.com/eve70a/CONTACT, Apache-2.0, ``m_solvpt.f90``).

Small sets (up to :data:`DENSE_MAX` elements, the squeal loop's default contact) gather the three as dense matrices from the Toeplitz
kernels (one gather per contact set, kept by the caller): :math:`C_{ab} = K(x_a - x_b, y_a - y_b)` and
:math:`P^{-1}_{ab} = k_P((x_a - x_b) \bmod n_x, (y_a - y_b) \bmod n_y)` with :math:`k_P` the spatial
kernel of the inverse symbol; a matrix-vector product (BLAS) is then 2-3 times cheaper than the FFTs
of the padded grid (the matrices stay in the cache). Large sets use FFTs: the exact product on the ``2nx x 2ny`` circulant embedding,
pruned (the input vanishes outside the first ``nx`` rows, the output is read there only, so the
y-transforms of the other rows are skipped), the fast product the same in float32.

Dense sets also give (issue 26) the exact product of tractions on a few elements from their columns
(:meth:`RestrictedTangential.apply_columns`, after a set update), the displacement at the positions
ahead of the set (:meth:`RestrictedTangential.displacement_ahead`, the next rolling step's memory)
and :math:`\max_i \sum_j |C_{ij}|` (``row_abs``, the error bound of the float32 product).
"""

from __future__ import annotations

import numpy as np
import scipy.fft as sfft
from scipy import ndimage

#: contact sets up to this many elements use dense restricted matrices (BLAS) instead of FFTs; measured
#: (1 thread, us per product, float32 / preconditioner / float64): 296 elements dense 24/24/42 against
#: FFT 72/52/85, 492: 67/62/130 against 170/146/160, 708: 215/325/1047 against 289/162/216
DENSE_MAX = 520


class RestrictedTangential:
    r"""Products of TANG on the contact elements ``idx`` (flat ``ix * ny + iy``) of a half-space grid.

    Parameters
    ----------
    hs : kernels.contact.halfspace.HalfSpace
        Influence kernels of the grid.
    idx : ndarray of int (m,)
        The contact elements.
    dense : bool, optional
        Dense matrices (True) or FFTs (False); default dense up to :data:`DENSE_MAX` elements.

    Attributes
    ----------
    diag : (float, float)
        :math:`C_{xx}`, :math:`C_{yy}` of an element on itself, m/Pa.
    row_abs : float or None
        Dense sets: :math:`\max_i \sum_j |C_{ij}|`, m/Pa, for the error bound of :meth:`apply_fast`
        (:func:`kernels.contact.tang_krylov.solve_tang_krylov`); None for FFT sets.
    ahead : ndarray of int or None
        Dense sets: the grid positions (flat) outside the set one element ahead (+x) of the set grown by
        one element, where :meth:`displacement_ahead` gives the displacement (a rolling step's memory,
        :class:`kernels.contact.contact.TransientContact`); None for FFT sets.
    """

    def __init__(self, hs, idx: np.ndarray, dense: bool | None = None):
        self.hs = hs
        self.idx = np.asarray(idx)
        self.m = self.idx.size
        self.dense = (self.m <= DENSE_MAX) if dense is None else bool(dense)
        nx, ny = hs.nx, hs.ny
        self.diag = (float(hs.xx.K[nx - 1, ny - 1]), float(hs.yy.K[nx - 1, ny - 1]))
        self._ix, self._iy = np.divmod(self.idx, ny)
        if self.dense:
            self._build_dense()
        else:
            self._build_fft()

    # -- dense (small sets) -------------------------------------------------------------------------
    def _build_dense(self):
        hs, ix, iy = self.hs, self._ix, self._iy
        nx, ny = hs.nx, hs.ny
        dx = ix[:, None] - ix[None, :]
        dy = iy[:, None] - iy[None, :]
        off = (dx + nx - 1) * (2 * ny - 1) + (dy + ny - 1)
        C = _block(*(k.K.ravel().take(off) for k in (hs.xx, hs.xy, hs.yy)))
        self._C = C
        # rows of the positions one element ahead (towards the leading edge, +x) of the set grown by one
        # element, outside the set: there the next step reads this step's displacement (its memory)
        mask = np.zeros((nx, ny), bool)
        mask.flat[self.idx] = True
        ahead = np.zeros_like(mask)
        ahead[1:] = ndimage.binary_dilation(mask, np.ones((3, 3), bool))[:-1]
        self.ahead = np.flatnonzero(ahead & ~mask)
        ax, ay = np.divmod(self.ahead, ny)
        aoff = (ax[:, None] - ix[None, :] + nx - 1) * (2 * ny - 1) + (ay[:, None] - iy[None, :] + ny - 1)
        xx, xy, yy = (k.K.ravel().take(aoff) for k in (hs.xx, hs.xy, hs.yy))
        self._Cahead = np.block([[xx, xy], [xy, yy]])
        self._C32 = C.astype(np.float32)
        self.row_abs = float(np.abs(C).sum(axis=1).max())
        # spatial kernels of the inverse Strang symbols, periodic on nx x ny
        pk = [sfft.irfft2(s, s=(nx, ny), workers=1) for s in hs._tangential_circulant_inverse]
        poff = (dx % nx) * ny + (dy % ny)
        self._P32 = _block(*(k.ravel().take(poff) for k in pk)).astype(np.float32)

    # -- FFT (large sets) ---------------------------------------------------------------------------
    def _build_fft(self):
        self.ahead = self.row_abs = None
        hs = self.hs
        nx, ny = hs.nx, hs.ny
        kxx, kxy, kyy = hs._tangential_fft
        self._k64 = (kxx, kxy, kyy)
        self._k32 = tuple(k.astype(np.complex64) for k in (kxx, kxy, kyy))
        self._grid = {dt: np.zeros((2, nx, ny), dt) for dt in (np.float64, np.float32)}
        ixx, ixy, iyy = hs._tangential_circulant_inverse
        self._pinv32 = tuple(k.astype(np.float32) for k in (ixx, ixy, iyy))

    def _fft_apply(self, t, dtype, kern):
        """Pruned circulant-embedding product: rfft over y of the nx rows, fft over x padded to 2nx."""
        nx, ny = self.hs.nx, self.hs.ny
        grid = self._grid[dtype]
        gflat = grid.reshape(2, -1)
        gflat[:, self.idx] = t
        Q = sfft.rfft(grid, n=2 * ny, axis=2, workers=1)
        gflat[:, self.idx] = 0.0
        Q = sfft.fft(Q, n=2 * nx, axis=1, overwrite_x=True, workers=1)
        kxx, kxy, kyy = kern
        q0 = Q[0].copy()
        Q[0] *= kxx
        Q[0] += kxy * Q[1]
        Q[1] *= kyy
        Q[1] += kxy * q0
        U = sfft.ifft(Q, axis=1, overwrite_x=True, workers=1)[:, :nx]
        u = sfft.irfft(U, n=2 * ny, axis=2, workers=1)[:, :, :ny]
        return u.reshape(2, nx * ny)[:, self.idx]

    # -- the three products -------------------------------------------------------------------------
    def apply(self, t: np.ndarray) -> np.ndarray:
        """Exact slip :math:`C t` (2, m), m, of tractions t (2, m), Pa (float64)."""
        if self.dense:
            return (self._C @ t.reshape(-1)).reshape(2, self.m)
        return self._fft_apply(t, np.float64, self._k64)

    def apply_columns(self, d: np.ndarray, elems: np.ndarray) -> np.ndarray:
        """Exact :math:`C d` (2, m), m, of tractions d (2, m), Pa, that vanish outside the elements ``elems``
        (indices into the set): dense sets from those columns of C, else :meth:`apply`."""
        if not self.dense:
            return self.apply(d)
        cols = np.concatenate([elems, self.m + elems])
        # C is symmetric: its rows are its columns, and rows are contiguous to gather
        return (d.reshape(-1).take(cols) @ self._C.take(cols, axis=0)).reshape(2, self.m)

    def displacement_ahead(self, t: np.ndarray) -> np.ndarray:
        """Exact displacement :math:`C t` (2, k), m, at the positions :attr:`ahead` (k, flat) of tractions
        t (2, m), Pa, on the set (dense sets only)."""
        return (self._Cahead @ t.reshape(-1)).reshape(2, -1)

    def apply_fast(self, t: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """:math:`C t` in float32 (relative error about 1e-7): the Krylov products of a Newton step.

        Parameters
        ----------
        t : ndarray (2, m)
            Tractions, Pa (any float dtype).
        out : ndarray of float32 (2 m,), optional
            Where the result goes (dense sets: no allocation; the Krylov loop passes its buffer).

        Returns
        -------
        ndarray of float32 (2, m)
            The slip, m (a view of ``out`` when given).
        """
        if self.dense:
            return _gemv32(self._C32, t, out).reshape(2, self.m)
        u = self._fft_apply(t.astype(np.float32), np.float32, self._k32)
        return _into(u, out).reshape(2, self.m)

    def precondition(self, r: np.ndarray, out: np.ndarray | None = None) -> np.ndarray:
        """Restricted inverse Strang circulant :math:`P^{-1} r` (2, m), float32, of r (2, m); ``out`` as
        :meth:`apply_fast`."""
        if self.dense:
            return _gemv32(self._P32, r, out).reshape(2, self.m)
        nx, ny = self.hs.nx, self.hs.ny
        grid = self._grid[np.float32]
        gflat = grid.reshape(2, -1)
        gflat[:, self.idx] = r
        R = sfft.rfft2(grid, axes=(1, 2), workers=1)
        gflat[:, self.idx] = 0.0
        ixx, ixy, iyy = self._pinv32
        r0 = R[0].copy()
        R[0] *= ixx
        R[0] += ixy * R[1]
        R[1] *= iyy
        R[1] += ixy * r0
        z = sfft.irfft2(R, s=(nx, ny), axes=(1, 2), workers=1).reshape(2, -1)[:, self.idx]
        return _into(z, out).reshape(2, self.m)


def _gemv32(M32, v, out):
    """float32 product M32 v of a (2, m) vector of any float dtype, into ``out`` (2 m,) when given."""
    v = v.reshape(-1)
    if v.dtype != np.float32:
        v = v.astype(np.float32)
    return np.matmul(M32, v, out=out)


def _into(u, out):
    """u (2, m) as float32 (2 m,), copied into ``out`` when given."""
    if out is None:
        return u.astype(np.float32).reshape(-1)
    np.copyto(out.reshape(u.shape), u, casting="same_kind")
    return out


def _block(xx, xy, yy):
    """(2m, 2m) symmetric block matrix [[xx, xy], [xy, yy]] of (m, m) blocks."""
    m = xx.shape[0]
    out = np.empty((2 * m, 2 * m), xx.dtype)
    out[:m, :m] = xx
    out[:m, m:] = xy
    out[m:, :m] = xy
    out[m:, m:] = yy
    return out
