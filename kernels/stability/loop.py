r"""The squeal loop as a linear map about steady rolling: its Jacobian, roots and the wheel mode of a root.

The time loop (:func:`kernels.squeal.simulate._run`) is a map :math:`y_{k+1} = \Phi(y_k)` of the recursion
states of the wheel and rail Green's functions and the contact step's own memory :math:`m` (SPOINT:
:math:`F', x'`). Every term :math:`p` of :math:`g[m] = \mathrm{Re}\sum_p R_p z_p^m + D\delta_{m0}`
(:mod:`kernels.dynamics.greens`) updates :math:`q_{p,k+1} = z_p q_{p,k} + \Delta F_k` and contributes
:math:`\mathrm{Re}(z_p R_p q_{p,k})` to the history :math:`h_k` of the relative displacement. Only the range
of :math:`R_p` is seen by the contact, so each term is kept in its minimal (observable) form: with the
thin SVD :math:`R_p = U_p S_p W_p^H` (rank :math:`r_p`: singular values above :data:`RANK_RTOL` of the
largest of all terms; 1 for a wheel mode, :math:`R_p \propto \phi\phi^T`),
:math:`w_p = W_p^H q_p`,

.. math::
    w_{p,k+1} = z_p w_{p,k} + W_p^H \Delta F_k, \qquad h_k = \mathrm{Re}\sum_p C_p w_{p,k}, \quad
    C_p = z_p U_p S_p,

written in real and imaginary parts (:math:`2 r_p` real states per term). The part dropped, :math:`q_p`
orthogonal to :math:`W_p`, never reaches the contact: it only adds the roots :math:`\ln z_p/\Delta t` (the
Green's function's own poles, decaying) and is left out of the roots returned.

The contact step linearised about the static state (:mod:`kernels.stability.steps`),
:math:`\delta F = F_m\,\delta m + F_h\,\delta h`, :math:`\delta m' = M_m\,\delta m + M_h\,\delta h`, closes the
loop (:math:`\Delta F` = the force change in directions 2, 3 that drives the Green's functions):

.. math::
    \begin{pmatrix}\delta w' \\ \delta m'\end{pmatrix} =
    \begin{pmatrix} A + B F_{h} C & B F_{m} \\ M_h C & M_m \end{pmatrix}
    \begin{pmatrix}\delta w \\ \delta m\end{pmatrix} = J\,\begin{pmatrix}\delta w \\ \delta m\end{pmatrix}.

Its eigenvalues :math:`\lambda` are the Floquet multipliers of the discrete-time recursion the time loop
runs, so the linear growth of any small perturbation is exact for that recursion (no frequency-domain
approximation, no aliasing assumption): roots :math:`s = \ln\lambda/\Delta t` (principal logarithm),
growth rate :math:`\mathrm{Re}\,s = \ln|\lambda|/\Delta t`, frequency :math:`|\arg\lambda|/(2\pi\Delta t)`.
Eigenvalues by LAPACK's ``geev`` (:func:`scipy.linalg.eig`) on one BLAS thread (the matrices are a few
hundred wide: threads only cost, and the result does not depend on the thread count).

Reference: the state-space form of a recursive convolution, e.g. Gustavsen & Semlyen, IEEE Trans. Power
Delivery 14 (1999) 1052 (vector fitting: poles and residues as a state-space model); Floquet/eigenvalue
stability of a discrete map, e.g. Åström & Wittenmark, *Computer-Controlled Systems*, 3rd ed., ch. 3.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np
import scipy.linalg as sl

#: a singular value of a residue R_p below this fraction of the largest of all the Green's function's
#: residues is not seen by the contact: a wheel mode's R = c phi phi^T has its second singular value at
#: round-off (~1e-17 relative), and a mode with round-off components at the contact point (the default
#: wheel's (0, 0) circumferential mode, phi_2, phi_3 ~ 1e-16) has all of them there
RANK_RTOL = 1e-10


@dataclass(frozen=True, eq=False)
class StepJacobian:
    r"""A contact step linearised about its static state (directions of ``h``: 2, 3).

    Parameters
    ----------
    F_m : (3, n_m) array
        :math:`\partial F/\partial m`, forces on the wheel (N) per unit of the step's memory.
    F_h : (3, 2) array
        :math:`\partial F/\partial h`, N/m: forces per unit history displacement.
    M_m : (n_m, n_m) array
        :math:`\partial m'/\partial m`.
    M_h : (n_m, 2) array
        :math:`\partial m'/\partial h`.
    memory : tuple of str
        What each memory entry is (e.g. ``("F1'", "F2'", ...)``), for reading an eigenvector.
    truncation : float
        Stated relative truncation error of the derivatives (0 where exact), -.
    """

    F_m: np.ndarray
    F_h: np.ndarray
    M_m: np.ndarray
    M_h: np.ndarray
    memory: tuple = ()
    truncation: float = 0.0

    def __post_init__(self):
        n = np.asarray(self.M_m).shape[0]
        for name, shape in (("F_m", (3, n)), ("F_h", (3, 2)), ("M_m", (n, n)), ("M_h", (n, 2))):
            a = np.asarray(getattr(self, name), float)
            if a.shape != shape or not np.all(np.isfinite(a)):
                raise ValueError(f"StepJacobian.{name} has shape {a.shape} (finite: {np.all(np.isfinite(a))}); "
                                 f"must be a finite {shape} array")
            object.__setattr__(self, name, a)

    @property
    def n_memory(self) -> int:
        return self.M_m.shape[0]

    @classmethod
    def uncoupled(cls, n_memory: int = 0) -> "StepJacobian":
        """A contact that does not answer the dynamics (all derivatives zero)."""
        return cls(np.zeros((3, n_memory)), np.zeros((3, 2)), np.zeros((n_memory, n_memory)),
                   np.zeros((n_memory, 2)))


@dataclass(frozen=True, eq=False)
class Realisation:
    r"""Real minimal state-space form of a recursion: :math:`w' = A w + B\,\Delta F`, :math:`h = C w`.

    ``term[i]`` is the Green's function term (index into its ``z``) state ``i`` belongs to.
    """

    A: np.ndarray
    B: np.ndarray
    C: np.ndarray
    term: np.ndarray


@functools.lru_cache(maxsize=32)
def realise(green) -> Realisation:
    """The minimal real realisation of an :class:`~kernels.dynamics.greens.ExponentialGreen`'s recursion
    (module docstring): per term the thin SVD of its residue, two real states per retained direction.
    Cached per Green's function object (they are compared by identity): the cases of a sweep that share
    a :class:`~kernels.dynamics.case.Dynamics` share it."""
    A, B, C, term = [], [], [], []
    svd = [np.linalg.svd(R) for R in green.R]
    smax = max((float(S[0]) for _, S, _ in svd), default=0.0)
    for p, (z, (U, S, Wh)) in enumerate(zip(green.z, svd)):
        r = int(np.sum(S > RANK_RTOL * smax)) if smax > 0 else 0
        for i in range(r):
            b = Wh[i]  # (2,) complex: w = W^H q
            c = z * U[:, i] * S[i]  # (2,) complex
            A.append(np.array([[z.real, -z.imag], [z.imag, z.real]]))
            B.append(np.vstack([b.real, b.imag]))
            C.append(np.column_stack([c.real, -c.imag]))
            term += [p, p]
    n = 2 * len(A)
    if n == 0:
        return Realisation(np.zeros((0, 0)), np.zeros((0, 2)), np.zeros((2, 0)), np.zeros(0, int))
    arrays = (sl.block_diag(*A), np.vstack(B), np.hstack(C), np.array(term))
    for a in arrays:  # shared through the cache
        a.setflags(write=False)
    return Realisation(*arrays)


def loop_jacobian(real: Realisation, step: StepJacobian) -> np.ndarray:
    """The Jacobian J of the closed loop (module docstring), states ``(w, m)``."""
    Fh, Fm = step.F_h[1:], step.F_m[1:]  # only F2, F3 drive the Green's functions (directions 2, 3)
    BC = real.B @ Fh @ real.C
    top = np.hstack([real.A + BC, real.B @ Fm])
    bottom = np.hstack([step.M_h @ real.C, step.M_m])
    return np.vstack([top, bottom])


_blas = None


def one_blas_thread():
    """Context running BLAS/LAPACK on one thread (the controller is built once: it scans the libraries)."""
    global _blas
    if _blas is None:
        from threadpoolctl import ThreadpoolController
        _blas = ThreadpoolController()
    return _blas.limit(limits=1, user_api="blas")


def multipliers(J: np.ndarray) -> np.ndarray:
    """Eigenvalues of ``J`` (LAPACK ``geev`` without vectors) on one BLAS thread."""
    with one_blas_thread():
        return sl.eigvals(J, check_finite=False)


def eigenvector(J: np.ndarray, lam: complex, iterations: int = 3) -> np.ndarray:
    r"""Right eigenvector of ``J`` for its eigenvalue ``lam`` by inverse iteration,
    :math:`(J - \tilde\lambda I)\,v_{i+1} = v_i` with :math:`\tilde\lambda` shifted off ``lam`` by
    1e-10 relative (one LU, a few solves: cheaper than all vectors of ``geev``), normalised to unit norm."""
    n = J.shape[0]
    shift = lam * (1.0 + 1e-10) + 1e-14
    vec = np.random.default_rng(0).standard_normal(n).astype(complex)
    with one_blas_thread():
        lu = sl.lu_factor(J.astype(complex) - shift * np.eye(n), check_finite=False)
        for _ in range(iterations):
            vec = sl.lu_solve(lu, vec, check_finite=False)
            vec /= np.linalg.norm(vec)
    return vec


def roots_of(lam: np.ndarray, dt: float) -> np.ndarray:
    """Continuous-time rates :math:`s = \\ln\\lambda/\\Delta t` (1/s, complex; -inf + 0j for lambda = 0)."""
    lam = np.asarray(lam, complex)
    zero = lam == 0
    with np.errstate(divide="ignore", invalid="ignore"):
        s = np.log(np.where(zero, 1.0, lam)) / dt
    return np.where(zero, complex(-np.inf, 0.0), s)


def term_shares(real: Realisation, vector: np.ndarray, n_terms: int) -> np.ndarray:
    """Per Green's function term, its share of the eigenvector's history displacement at the contact:
    :math:`|C_p w_p|^2 / \\sum_q |C_q w_q|^2` (the contact's view of which body, which mode moves)."""
    w = vector[: real.A.shape[0]]
    contrib = np.zeros((2, n_terms), complex)
    np.add.at(contrib.T, real.term, (real.C * w[None, :]).T)  # each term's contribution to h
    out = np.sum(np.abs(contrib) ** 2, axis=0)
    total = out.sum()
    return out / total if total > 0 else out


__all__ = ["StepJacobian", "Realisation", "realise", "loop_jacobian", "multipliers", "eigenvector", "roots_of",
           "term_shares", "one_blas_thread", "RANK_RTOL"]
