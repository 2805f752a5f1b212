r"""Linear stability of the squeal loop about steady rolling (:func:`linear_stability`).

The time loop of :func:`kernels.simulate` is a map :math:`y_{k+1} = \Phi(y_k)` of the Green's functions'
recursion states and the contact step's memory; its Jacobian at the static equilibrium the loop starts
from has eigenvalues :math:`\lambda` (Floquet multipliers of the recursion), and

.. math::
    s = \frac{\ln\lambda}{\Delta t}, \qquad \sigma = \mathrm{Re}\,s = \frac{\ln|\lambda|}{\Delta t}, \qquad
    f = \frac{|\arg\lambda|}{2\pi\Delta t}

are the growth rate (1/s) and frequency (Hz) at which a small perturbation grows or decays, exactly for the
discrete recursion the time loop runs. Modules: :mod:`~kernels.stability.loop` (the recursions' minimal
state-space form, the closed-loop Jacobian, roots, the wheel-mode shares of a root),
:mod:`~kernels.stability.steps` (each contact model's step linearised), :mod:`~kernels.stability.linear`
(the entry point and its result).
"""

from .linear import LINEAR_METRICS, LINEAR_MODELS, LinearStability, WheelMode, linear_batch, linear_stability

__all__ = ["LINEAR_METRICS", "LINEAR_MODELS", "LinearStability", "WheelMode", "linear_batch", "linear_stability"]
