"""``virtual-lab study factorial``: the parametric study of report 99-1 (Figures 4.11–4.13
and the figures of Chapter V) for the published and the consistent formulation side by side.

Outputs (stresses in psi, strains in in/in):
* ``factorial_curves.csv`` — every curve of the three factorials (each box at σ3 = 5, 10, 20,
  30 psi, 50 increments) and of the one-dimensional compression of the 3D array to 100 psi;
* ``fan_<array>_<test>_<parameter>.png`` — stress–strain fans for E, ν, F and σ3 around a
  base box (Figures 5.2–5.5, 5.8–5.10, 5.13–5.16, 5.25–5.28), both formulations;
* ``mz_vs_sigma3.csv/.png`` — M_z = Δσ1/ε1 at Δσ1 = 2 psi against σ3 (Figure 5.18; the
  report's Table V.2 numbers are withheld from our copy, so the level is ours: below the
  collapse of the loose 3D array at σ3 = 5 psi in both formulations);
* ``table_v3.csv/.md`` — the stress ratio Δσ3/Δσ1 of one-dimensional compression of the 3D
  array (μ = 0.2, F = 0.2, E = 5e6 psi, σ3 = 5 psi) against the printed Table V.3;
* ``summary.md``.
"""

from __future__ import annotations

import numpy as np
import pandas as pd

from .executors import run_tasks
from .output import StudyOutput, markdown_table

from ..constants import PSI

FACTORIALS = {
    # name: (array, test, F, nu, E [psi], to [psi])
    "Figure 4.11": ("loose-planar", "one-dimensional", (0.05, 0.10, 0.15, 0.20), (0.10, 0.15, 0.20, 0.25, 0.30),
                    (5e6, 7e6, 8e6, 9e6, 10e6, 13e6), 50.0),
    # Figure 4.12 lists nu = 0.5; the contact law needs nu < 0.5: 0.49 stands for it
    "Figure 4.12": ("dense-planar", "triaxial", (0.2, 0.3, 0.4, 0.5), (0.2, 0.3, 0.4, 0.49),
                    (5e6, 8e6, 8.5e6, 13e6, 15e6, 20e6), 50.0),
    "Figure 4.13": ("loose-3d", "triaxial", (0.2, 0.4), (0.2, 0.4), (5e6, 10e6, 15e6, 20e6), 50.0),
    "Figure 4.13 (one-dimensional)": ("loose-3d", "one-dimensional", (0.2, 0.4), (0.2, 0.4), (5e6, 10e6, 15e6, 20e6), 100.0),
}
SIGMA3 = (5.0, 10.0, 20.0, 30.0)
FANS = {
    # (array, test): base (E psi, nu, F, sigma3 psi), to [psi], figure numbers
    ("loose-planar", "one-dimensional"): ((8e6, 0.2, 0.15, 10.0), 50.0, "Figures 5.2-5.5"),
    ("dense-planar", "triaxial"): ((8.5e6, 0.3, 0.3, 10.0), 50.0, "Figures 5.6-5.10"),
    ("loose-3d", "triaxial"): ((10e6, 0.2, 0.2, 10.0), 8.0, "Figures 5.13-5.16"),
    ("loose-3d", "one-dimensional"): ((10e6, 0.2, 0.2, 10.0), 100.0, "Figures 5.25-5.28"),
}
FAN_VALUES = {"E": (5e6, 10e6, 15e6, 20e6), "nu": (0.1, 0.2, 0.3, 0.4), "F": (0.1, 0.2, 0.3, 0.4), "sigma3": (5.0, 10.0, 20.0, 30.0)}
TABLE_V3 = [(5.32, 0.8637e-4, 0.4929), (9.15, 0.1463e-3, 0.5196), (12.88, 0.2015e-3, 0.5448), (16.50, 0.2526e-3, 0.5730),
            (19.97, 0.2984e-3, 0.6237), (23.37, 0.3385e-3, 0.6237), (27.76, 0.3770e-3, 0.6237), (30.15, 0.4142e-3, 0.6237),
            (33.54, 0.4502e-3, 0.6237), (50.50, 0.6165e-3, 0.6237), (80.46, 0.8735e-3, 0.6237)]


def curves_task(array, formulation, test, F, nu, E_psi, s3_psi, to_psi, steps, tag):
    """One vectorised batch of curves → list of row dicts (display units)."""
    from ..specimen.drivers import run_test
    from ..specimen.factory import DEFAULT_RADIUS, make_specimen

    F, nu, E_psi, s3_psi = (np.asarray(a, float) for a in (F, nu, E_psi, s3_psi))
    # the arrays' strains do not depend on the sphere radius
    model = make_specimen("particulate", array=array, formulation=formulation, modulus=E_psi * PSI, poisson=nu, friction=F,
                          radius=DEFAULT_RADIUS)
    d = np.linspace(to_psi / steps, to_psi, steps) * PSI
    c = run_test(model, test, s3_psi * PSI, d)
    rows = []
    for p in range(c.P):
        for row in c.rows(p):
            rows.append({"study": tag, "array": array, "formulation": formulation, "test": test,
                         "E [psi]": float(E_psi[p]), "nu": float(nu[p]), "F": float(F[p]), "sigma3_0 [psi]": float(s3_psi[p]),
                         "dsigma1 [psi]": row["dsigma1"] / PSI, "sigma1 [psi]": row["sigma1"] / PSI,
                         "sigma3 [psi]": row["sigma3"] / PSI, "eps1 [in/in]": row["eps1"], "eps3 [in/in]": row["eps3"],
                         "state": row["state"]})
    return rows


def _grid(F, nu, E, s3):
    g = np.meshgrid(np.array(F), np.array(nu), np.array(E), np.array(s3), indexing="ij")
    return [x.ravel() for x in g]


def build_tasks():
    tasks = []
    for tag, (array, test, F, nu, E, to) in FACTORIALS.items():
        for form in ("published", "consistent"):
            f, n, e, s = _grid(F, nu, E, SIGMA3)
            tasks.append((array, form, test, f, n, e, s, to, 50, tag))
    for (array, test), ((E0, nu0, F0, s30), to, figs) in FANS.items():
        for par, vals in FAN_VALUES.items():
            base = {"E": E0, "nu": nu0, "F": F0, "sigma3": s30}
            cols = {k: np.full(len(vals), v, float) for k, v in base.items()}
            cols[par] = np.array(vals, float)
            for form in ("published", "consistent"):
                tasks.append((array, form, test, cols["F"], cols["nu"], cols["E"], cols["sigma3"], to, 50,
                              f"fan {array} {test} {par}"))
    s3s = np.arange(5.0, 31.0, 2.5)
    for form in ("published", "consistent"):
        tasks.append(("loose-3d", form, "triaxial", np.full(s3s.size, 0.2), np.full(s3s.size, 0.2), np.full(s3s.size, 10e6),
                      s3s, 2.0, 20, "Mz"))
        tasks.append(("loose-3d", form, "one-dimensional", [0.2], [0.2], [5e6], [5.0], 80.46, 400, "Table V.3"))
    return tasks


def run(out_dir, executor="processes", scheduler=None, workers=None, quiet=True):
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    tasks = build_tasks()
    results = run_tasks(curves_task, tasks, executor=executor, scheduler=scheduler, workers=workers,
                        desc="factorial", quiet=quiet)
    df = pd.DataFrame([r for rows in results for r in rows])
    with StudyOutput(out_dir) as out:
        fac = df[df["study"].str.startswith("Figure")]
        out.write_csv("factorial_curves.csv", fac)
        # fans
        for (array, test), (_, _, figs) in FANS.items():
            for par in FAN_VALUES:
                sub = df[df["study"] == f"fan {array} {test} {par}"]
                fig, axes = plt.subplots(1, 2, figsize=(10, 4), sharey=True)
                for ax, form in zip(axes, ("published", "consistent")):
                    s = sub[sub["formulation"] == form]
                    key = {"E": "E [psi]", "nu": "nu", "F": "F", "sigma3": "sigma3_0 [psi]"}[par]
                    for v, c in s.groupby(key):
                        ok = c["eps1 [in/in]"].notna()
                        ax.plot(100 * c.loc[ok, "eps1 [in/in]"], c.loc[ok, "dsigma1 [psi]"], marker=".", ms=3, label=f"{par} = {v:g}")
                    ax.set_title(f"{form}")
                    ax.set_xlabel("strain ε1 [%]")
                    ax.legend(fontsize=7)
                axes[0].set_ylabel("Δσ1 [psi]")
                fig.suptitle(f"{array}, {test}: effect of {par} ({figs})")
                fig.tight_layout()
                out.savefig(f"fan_{array}_{test}_{par}.png", fig)
                plt.close(fig)
        # M_z against sigma3
        mz = df[(df["study"] == "Mz")]
        last = mz[np.isclose(mz["dsigma1 [psi]"], 2.0)].copy()
        last["Mz [psi]"] = np.where(last["eps1 [in/in]"].notna(), last["dsigma1 [psi]"] / last["eps1 [in/in]"], np.nan)
        mz_tab = last.pivot_table(index="sigma3_0 [psi]", columns="formulation", values="Mz [psi]").reset_index()
        mz_tab.columns = ["sigma3 [psi]"] + [f"Mz {c} [psi]" for c in mz_tab.columns[1:]]
        out.write_csv("mz_vs_sigma3.csv", mz_tab)
        fig, ax = plt.subplots(figsize=(6, 4))
        for c in mz_tab.columns[1:]:
            ax.plot(mz_tab["sigma3 [psi]"], mz_tab[c], marker="o", label=c.replace(" [psi]", ""))
        ax.set_xlabel("confining pressure σ3 [psi]")
        ax.set_ylabel("M_z = Δσ1/ε1 at Δσ1 = 2 psi [psi]")
        ax.set_title("loose 3D array, triaxial (Figure 5.18)")
        ax.legend()
        fig.tight_layout()
        out.savefig("mz_vs_sigma3.png", fig)
        plt.close(fig)
        # Table V.3
        t3 = df[df["study"] == "Table V.3"]
        rows = []
        for ds, e_print, r_print in TABLE_V3:
            row = {"dsigma1 [psi]": ds, "printed eps1 [in/in]": e_print, "printed stress ratio": r_print}
            for form in ("published", "consistent"):
                s = t3[t3["formulation"] == form]
                k = int(np.argmin(np.abs(s["dsigma1 [psi]"].to_numpy() - ds)))
                r = s.iloc[k]
                row[f"{form} eps1 [in/in]"] = r["eps1 [in/in]"] if r["eps1 [in/in]"] == r["eps1 [in/in]"] else None
                row[f"{form} stress ratio"] = (r["sigma3 [psi]"] - 5.0) / r["dsigma1 [psi]"]
                row[f"{form} state"] = r["state"]
            rows.append(row)
        t3tab = pd.DataFrame(rows)
        out.write_csv("table_v3.csv", t3tab)
        out.write_text("table_v3.md", "# Table V.3 against the library\n\n" + markdown_table(t3tab) + "\n\nSee docs/table-v3.md for the investigation.\n")
        summary = ["# Parametric study (report 99-1, Figures 4.11-4.13 and Chapter V)", "",
                   f"{len(fac.groupby(['study', 'formulation', 'E [psi]', 'nu', 'F', 'sigma3_0 [psi]']))} factorial curves "
                   f"in factorial_curves.csv (stresses psi, strains in/in).", "",
                   "## M_z against sigma3 (Figure 5.18)", "", markdown_table(mz_tab), "",
                   "## Table V.3", "", markdown_table(t3tab)]
        out.write_text("summary.md", "\n".join(summary) + "\n")
        out.write_timings(executor)
    return out.files
