"""The solve errors of the kernels: what a case may legitimately fail with.

A sweep records a case that raises a :class:`SolveError` as *failed*, with the message as its reason,
and goes on with the others; any other exception is a programming error and stops the run loudly
(``services.runner``). Every class derives from ``RuntimeError``.
"""


class SolveError(RuntimeError):
    """The equations of a case could not be solved (the case is recorded as failed)."""


class ContactSolveError(SolveError):
    """The contact equations of a time step could not be solved (SPOINT Newton, FASTSIM grid, CONTACT)."""


class NormalSolveError(ContactSolveError):
    """Kalker's NORM (the normal contact problem) did not converge."""


class TangentialSolveError(ContactSolveError):
    """Kalker's TANG (the tangential contact problem) did not converge."""


__all__ = ["SolveError", "ContactSolveError", "NormalSolveError", "TangentialSolveError"]


class InputFileMissing(ValueError):
    """A case names an input file (``Case.wheel``, ``Case.traction_curve``) that is not on this machine. Bad
    input when a case is made to run; where a stored case is only rebuilt (a shared store's ``verify`` or
    report), what cannot be checked without the file (its case key) is left unchecked instead."""
