r"""The report's local friction laws (issue 28): each case group's local law :math:`\mu(s)` beside its global curve.

A store's cases carry their local law (``friction_law``, ``mu`` = :math:`\mu_s`, ``mu_kinetic``,
``friction_velocity``, and a second term's ``friction_amplitude2``, ``friction_velocity2``;
:class:`kernels.contact.friction_law.FrictionLaw`). Cases with the same law form a
group; a group's global curve is the stored SPOINT curve its cases use (``friction_curve``, derived from
CONTACT with the law, paper §3.3.1), absent for a group of CONTACT cases alone. The figure has one panel
per group with a non-Coulomb law: the law (what each contact element obeys, dashed) and the global
traction coefficient :math:`|F_2|/F_3` of the whole contact (solid), which lies below the law where part
of the contact still sticks and meets it in full slip. Coulomb groups are the ordinary friction-curve
figure (:func:`services.figures.friction_curves`).
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from . import store as st

#: the Case fields of a local law, in FrictionLaw's order
LAW_FIELDS = ("friction_law", "mu", "mu_kinetic", "friction_velocity")
#: the Case fields of a law's second term (absent from stores written before two-term laws: one term there)
SECOND_TERM_FIELDS = ("friction_amplitude2", "friction_velocity2")


def law_name(law) -> str:
    """A law in a few characters: ``kind mu_s->mu_k v=v`` and, for two terms, ``+ a2 at v2``."""
    name = f"{law.kind} {law.mu_static:g}->{law.mu_kinetic:g} v={law.velocity:g}"
    return name + "".join(f" + {a:g} at v={vel:g}" for a, vel in law.terms[1:])


@dataclass(frozen=True)
class LawGroup:
    """Cases sharing one non-Coulomb local law, and the stored global curve they use (None: not stored)."""

    law: object
    cases: tuple
    models: tuple
    curve: object = None

    @property
    def label(self) -> str:
        law = self.law
        second = "".join(f", + {a:.3g} at v2 = {vel:.3g} m/s" for a, vel in law.terms[1:])
        return (f"{law.kind} μs = {law.mu_static:.3g} → μk = {law.mu_kinetic:.3g}, v = {law.velocity:.3g} m/s"
                f"{second} ({len(self.cases)} case{'s' if len(self.cases) != 1 else ''}: {', '.join(self.models)})")


def law_groups(ds) -> list[LawGroup]:
    """The store's cases grouped by their local law, non-Coulomb laws only, in order of first case."""
    if any(f not in ds.variables for f in LAW_FIELDS):
        return []
    kind = [str(k) for k in st.values(ds, "friction_law")]
    model = [str(m) for m in st.values(ds, "model")] if "model" in ds.variables else ["?"] * len(kind)
    idx = np.asarray(st.values(ds, "friction_curve"), int) if "friction_curve" in ds.variables else None
    curves = st.friction_curves(ds)
    fields = LAW_FIELDS + tuple(f for f in SECOND_TERM_FIELDS if f in ds.variables)
    cols = list(zip(*(st.values(ds, f).tolist() for f in fields)))
    groups: dict = {}
    laws: dict = {}
    for c in range(len(kind)):
        if kind[c] == "coulomb":
            continue
        if cols[c] not in laws:  # one Case rebuilt per distinct law, not per case
            # the law its curve is derived from: cases differing only in memory share law and curve
            laws[cols[c]] = st.case_of(ds, c, input_files=False).curve_friction
        law = laws[cols[c]]
        if law.is_constant:
            continue
        g = groups.setdefault(law.key, {"law": law, "cases": [], "models": [], "curve": None})
        g["cases"].append(c)
        if model[c] not in g["models"]:
            g["models"].append(model[c])
        if g["curve"] is None and idx is not None and 0 <= idx[c] < len(curves):
            g["curve"] = curves[idx[c]]
    return [LawGroup(g["law"], tuple(g["cases"]), tuple(g["models"]), g["curve"]) for g in groups.values()]


def local_law_figure(ds, path) -> list[LawGroup]:
    """Draw each non-Coulomb group's local law and global curve (one panel each) and write their CSV
    (``group, law, s [m/s], local mu(s), global mu(s)``); [] and no file when the store has none."""
    groups = law_groups(ds)
    if not groups:
        return []
    from .figures import _grid_axes, _write_csv, plt  # noqa: PLC0415  (figures sets the Agg backend first)

    fig, axes = _grid_axes(len(groups), max_cols=3, size=(4.4, 3.4))
    rows = []
    for k, (g, ax) in enumerate(zip(groups, axes)):
        law = g.law
        s_max = float(g.curve.s[-1]) if g.curve is not None else 10.0 * max(law.velocities)
        s = np.concatenate([[0.0], np.geomspace(1e-4, s_max, 400)])
        ax.plot(s, law.mu(s), "k--", lw=1.2, label="local law μ(s)")
        if g.curve is not None:
            ax.plot(g.curve.s, g.curve.mu, "C0-", lw=1.5, label="global |F2|/F3 (CONTACT)")
        ax.axhline(law.mu_kinetic, color="0.6", ls=":", lw=0.8)
        ax.set_title(g.label, fontsize=7)
        ax.set_xscale("symlog", linthresh=0.01)  # the creep rise (s < 0.1 m/s) and the fall (to 10 v) both
        ax.set_xlim(0.0, s_max * 1.05)
        ax.set_xlabel("slip velocity s (m/s), linear below 0.01")
        ax.set_ylabel("friction / traction coefficient")
        ax.grid(alpha=0.3)
        ax.legend(fontsize=7)
        name = law_name(law)
        # at the global curve's own nodes (exact, no interpolation); the law alone on its grid otherwise
        nodes, gvals = (g.curve.s, g.curve.mu) if g.curve is not None else (s, np.full(s.shape, np.nan))
        rows += [{"group": k, "law": name, "cases": " ".join(map(str, g.cases)), "s [m/s]": float(x),
                  "local mu(s)": float(law.mu(x)), "global mu(s)": float(m)} for x, m in zip(nodes, gvals)]
    fig.savefig(path, dpi=90)
    plt.close(fig)
    _write_csv(path, rows)
    return groups


__all__ = ["LawGroup", "law_groups", "law_name", "local_law_figure"]
