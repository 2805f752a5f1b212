"""Sweep definitions (TOML, one file per shipped sweep) and their parsing and expansion.

``load_spec("demo")`` reads a shipped spec (``sweeps/demo.toml``), ``load_spec("my.toml")`` a file;
:meth:`Spec.cases` expands it into validated :class:`kernels.Case` objects.
"""

from .spec import Reference, Spec, load_spec, parse_spec, shipped_specs

__all__ = ["Reference", "Spec", "load_spec", "parse_spec", "shipped_specs"]
