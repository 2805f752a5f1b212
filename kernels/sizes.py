r"""Sizes a case implies before it runs: the CONTACT grid its model builds and that grid's memory.

A sweep checks these when its spec is read (:mod:`sweeps.spec`), so a case whose CONTACT grid the
solver would refuse (:class:`kernels.contact.norm.Grid`: at most :data:`GRID_MAX` elements a side) or
could not hold in memory is refused with the spec's file and key before anything runs -- not after
the friction curves were derived.

The grid: square elements of the rolling step, :math:`\Delta x \times \Delta x`, over the Hertz ellipse
enlarged by :data:`kernels.contact.contact.MARGIN` (:func:`kernels.contact.contact.hertz_window`):
:math:`n_x = \mathrm{round}(2 m a / \Delta x)`, :math:`n_y = \mathrm{round}(2 m b / \Delta x)`. The models that
build it per case: CONTACT (lagged and implicit), and every model whose friction curve or calibration is
derived from CONTACT on the case's grid (SPOINT, SPOINT-T).
"""

from __future__ import annotations

import functools

#: most elements a side of a CONTACT grid (kernels.contact.norm.Grid refuses more)
GRID_MAX = 4096
#: bytes per element of a CONTACT grid on the FFT path (influence kernels of 2nx x 2ny, 3 real + 3 complex
#: spectra, and the working arrays: an upper estimate; the dense path is used below 3000 elements only)
GRID_BYTES_PER_ELEMENT = 4 * (3 * 8 + 3 * 16) + 64


def uses_contact_grid(model: str) -> bool:
    """Whether a case of ``model`` builds a CONTACT grid of its own step (itself, its friction curve or its
    calibration)."""
    from .registry import CONTACT_MODELS
    m = CONTACT_MODELS[model]
    return m.stepper.rsplit(":", 1)[-1].startswith("Contact") or bool(m.friction_curve) or bool(m.calibration)


def contact_grid(case) -> tuple[int, int] | None:
    """(nx, ny) of the CONTACT grid the case's model builds, or None when it builds none."""
    if not uses_contact_grid(case.model):
        return None
    g, m = case.geometry, case.material
    return _grid(g.A, g.B, float(case.preload), m.G, m.nu, float(case.dx))


@functools.lru_cache(maxsize=4096)
def _grid(A, B, N, G, nu, dx) -> tuple[int, int]:
    from .contact.contact import MARGIN
    from .contact.hertz import hertz
    h = hertz(A, B, N, G, nu)
    return (max(1, int(round(2 * MARGIN * h.a / dx))), max(1, int(round(2 * MARGIN * h.b / dx))))


def grid_bytes(shape) -> int:
    """Estimated memory of a CONTACT grid of ``shape`` (nx, ny), bytes."""
    nx, ny = shape
    return int(GRID_BYTES_PER_ELEMENT * nx * ny)


def check_case(case, memory_bytes: int | None = None) -> None:
    """Refuse a case whose CONTACT grid is too large (ValueError naming ``Case.dx``, the grid and why).

    ``memory_bytes``: the memory one case may use (default: half this machine's).
    """
    shape = contact_grid(case)
    if shape is None:
        return
    nx, ny = shape
    what = (f"Case.dx = {case.dx!r} is not allowed for model {case.model!r}: its CONTACT grid over the Hertz "
            f"contact at preload {case.preload:g} N is {nx} x {ny} elements of dx x dx")
    if max(nx, ny) > GRID_MAX:
        smallest = case.dx * max(nx, ny) / GRID_MAX
        raise ValueError(f"{what}, more than the {GRID_MAX} a side the CONTACT solver allows; dx must be at "
                         f">= {smallest:.3g} m here")
    limit = memory_bytes if memory_bytes is not None else physical_memory() // 2
    need = grid_bytes(shape)
    if limit and need > limit:
        raise ValueError(f"{what}, about {need / 2**30:.1f} GiB of memory per case, more than the "
                         f"{limit / 2**30:.1f} GiB available (half this machine's); choose a larger dx")


def physical_memory() -> int:
    """This machine's physical memory, bytes (0 if unknown)."""
    import os
    try:
        return int(os.sysconf("SC_PAGE_SIZE") * os.sysconf("SC_PHYS_PAGES"))
    except (ValueError, OSError, AttributeError):
        return 0
