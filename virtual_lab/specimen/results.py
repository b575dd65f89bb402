"""Result objects of the Python API: a stress–strain curve and a contact response.

They wrap what the drivers and the contact laws return (:class:`~.drivers.Curve`, the dict of
:func:`~.contact.contact_path`) without recomputing anything, and add tables
(``to_pandas()``: SI, units in the column names) and plots (``plot()``: matplotlib is imported
inside it, so the results cost nothing to build without it).

Parameter sets (python-control's "squeeze" convention): a curve of a specimen with one
parameter set has arrays of shape (S,) over the S requested points and one list of events;
with P > 1 sets the arrays are (P, S), the events one list per set, and ``curve[p]`` is the
curve of set p alone.  ``len(curve)`` is always P.
"""

from __future__ import annotations

import numpy as np

from ..constants import PSI
from ..errors import InputError
from ..events import Event
from .drivers import Curve

#: (factor to Pa, label) of the plot's stress axis; strains are plotted in %
_PLOT_UNITS = {"si": (1e3, "kPa"), "us": (PSI, "psi")}


def _squeeze(per_set: list, P: int):
    return per_set[0] if P == 1 else per_set


class StressStrainCurve:
    """A stress–strain curve from the hydrostatic state (``Specimen.triaxial`` and siblings).

    Attributes (SI; shapes (S,) for one parameter set, (P, S) for P sets, see the module
    docstring):

    test       : ``"triaxial"``, ``"one-dimensional"``, ``"proportional"`` or ``"stress-path"``
    dsigma1    : (S,) requested increments of σ1 from the hydrostatic state [Pa]
    sigma1, sigma3 : stresses carried [Pa] (the requested ones on failed points)
    eps1, eps3 : masked arrays of strain increments from the hydrostatic state [-],
                 compression positive; masked where the specimen had failed
    state      : state names per point (``elastic``, ``slipping``, ``sliding``, ``failed``)
    events     : :class:`~virtual_lab.events.Event` list (stresses in ``values`` [Pa])
    sliding_onset, collapse : the first such event or None
    contact_opening : list of those events
    parameters : the specimen's parameters (floats, or (P,) arrays), SI; their units in
                 ``parameter_units``
    result     : the drivers' :class:`~virtual_lab.specimen.drivers.Curve` itself
    """

    def __init__(self, result: Curve, parameters: dict, units: dict, description: str = ""):
        self.result = result
        self._parameters = {k: np.broadcast_to(np.asarray(v, float), (result.P,)) for k, v in parameters.items()}
        self.parameter_units = dict(units)
        self.description = description

    # ------------------------------------------------------------------ sets
    @property
    def P(self) -> int:
        """Number of parameter sets [-]."""
        return self.result.P

    def __len__(self) -> int:
        return self.P

    def __getitem__(self, p: int) -> "StressStrainCurve":
        """The curve of parameter set ``p`` alone."""
        if isinstance(p, bool) or not isinstance(p, (int, np.integer)) or not -self.P <= p < self.P:
            raise InputError("set", p, f"an integer index of the {self.P} parameter set(s)")
        p = int(p) % self.P
        r = self.result
        one = Curve(r.test, r.dsigma1, r.sigma1[p:p + 1], r.sigma3[p:p + 1], r.eps1[p:p + 1], r.eps3[p:p + 1],
                    r.state[p:p + 1], [r.events[p]])
        return StressStrainCurve(one, {k: v[p] for k, v in self._parameters.items()}, self.parameter_units,
                                 self.description)

    def __iter__(self):
        return (self[p] for p in range(self.P))

    def _rowwise(self, array):
        return array[0] if self.P == 1 else array

    # ------------------------------------------------------------------ data
    @property
    def test(self) -> str:
        """Name of the test (no unit)."""
        return self.result.test

    @property
    def dsigma1(self) -> np.ndarray:
        """Requested increments of σ1 from the hydrostatic state [Pa]."""
        return self.result.dsigma1

    @property
    def sigma1(self) -> np.ndarray:
        """Axial stress carried [Pa]."""
        return self._rowwise(self.result.sigma1)

    @property
    def sigma3(self) -> np.ndarray:
        """Radial stress carried [Pa]."""
        return self._rowwise(self.result.sigma3)

    @property
    def eps1(self) -> np.ma.MaskedArray:
        """Axial strain increment [-], compression positive, masked after failure."""
        return self._rowwise(self.result.eps1)

    @property
    def eps3(self) -> np.ma.MaskedArray:
        """Radial strain increment [-], compression positive, masked after failure."""
        return self._rowwise(self.result.eps3)

    @property
    def state(self) -> list:
        """State name of each point (no unit)."""
        return _squeeze([self.result.state_names(p) for p in range(self.P)], self.P)

    @property
    def events(self) -> list:
        """Events (stresses in their ``values`` [Pa])."""
        return _squeeze([list(e) for e in self.result.events], self.P)

    def _first(self, kind: str):
        return _squeeze([next((e for e in evs if e.kind == kind), None) for evs in self.result.events], self.P)

    @property
    def sliding_onset(self) -> Event | None:
        """First sliding-onset event (σ1, σ3, Δσ1 [Pa] in its ``values``) or None."""
        return self._first("sliding_onset")

    @property
    def collapse(self) -> Event | None:
        """Collapse event (σ1, σ3, Δσ1 [Pa] in its ``values``) or None."""
        return self._first("collapse")

    @property
    def contact_opening(self) -> list:
        """Contact-opening events (σ1, σ3 [Pa] and the number of contacts)."""
        return _squeeze([[e for e in evs if e.kind == "contact_opening"] for evs in self.result.events], self.P)

    @property
    def parameters(self) -> dict:
        """The specimen's parameters, SI (units in :attr:`parameter_units`)."""
        return {k: (float(v[0]) if self.P == 1 else v.copy()) for k, v in self._parameters.items()}

    def rows(self) -> list[dict]:
        """Points as dicts (``dsigma1``, ``sigma1``, ``sigma3`` [Pa], ``eps1``, ``eps3`` [-] or
        None after failure, ``state``); for P > 1 each row also has its ``set``."""
        if self.P == 1:
            return self.result.rows(0)
        return [{"set": p, **row} for p in range(self.P) for row in self.result.rows(p)]

    def to_pandas(self):
        """The points as a DataFrame, SI with the units in the column names: ``dsigma1 [Pa]``,
        ``sigma1 [Pa]``, ``sigma3 [Pa]``, ``eps1 [-]``, ``eps3 [-]`` (NaN after failure, where
        ``state`` is ``failed``), ``state``.  For P > 1 sets, one block per set, led by a ``set``
        column and the parameters of the set (e.g. ``modulus [Pa]``)."""
        import pandas as pd

        if self.P == 1:
            return self.result.to_pandas(0)
        frames = []
        for p in range(self.P):
            frame = self.result.to_pandas(p)
            lead = {"set": p, **{f"{k} [{self.parameter_units[k]}]": float(v[p]) for k, v in self._parameters.items()}}
            for position, (column, value) in enumerate(lead.items()):
                frame.insert(position, column, value)
            frames.append(frame)
        return pd.concat(frames, ignore_index=True)

    # ------------------------------------------------------------------ plot
    def plot(self, ax=None, strain: str = "eps1", units: str = "si"):
        """Δσ1 against the strain, from the hydrostatic origin; sliding onset marked ``o``,
        collapse as a dotted line.  Returns the matplotlib Axes (a new Figure's, without pyplot,
        when ``ax`` is None).

        strain : ``"eps1"`` (axial) or ``"eps3"`` (radial), plotted in [%]
        units  : ``"si"`` (stresses in kPa) or ``"us"`` (psi)
        """
        if strain not in ("eps1", "eps3"):
            raise InputError("strain", strain, "eps1 or eps3")
        if units not in _PLOT_UNITS:
            raise InputError("units", units, "si or us")
        factor, label = _PLOT_UNITS[units]
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(6.4, 4.4), layout="constrained").subplots()
        r = self.result
        eps_all = getattr(r, strain)
        for p in range(self.P):
            ok = ~np.ma.getmaskarray(eps_all)[p]
            x = np.concatenate([[0.0], 100.0 * np.asarray(eps_all[p][ok])])
            y = np.concatenate([[0.0], np.asarray(r.dsigma1)[ok] / factor])
            (line,) = ax.plot(x, y, label=self._set_label(p))
            for e in r.events[p]:
                if e.kind == "collapse" and "dsigma1" in e.values:
                    ax.axhline(e.values["dsigma1"] / factor, ls=":", color=line.get_color())
                elif e.kind == "sliding_onset" and "dsigma1" in e.values:
                    ax.plot(*self._onset_point(p, e, eps_all, factor), "o", color=line.get_color())
        ax.set_xlabel(f"{'axial' if strain == 'eps1' else 'radial'} strain {'ε1' if strain == 'eps1' else 'ε3'} [%]")
        ax.set_ylabel(f"Δσ1 [{label}]")
        ax.set_title(f"{self.description}{', ' if self.description else ''}{self.test}", fontsize=9)
        ax.grid(True, alpha=0.3)
        if self.P > 1:
            ax.legend(fontsize=7)
        return ax

    def _set_label(self, p: int) -> str:
        varying = [k for k, v in self._parameters.items() if np.ptp(v) > 0]
        return ", ".join(f"{k} = {self._parameters[k][p]:.4g} {self.parameter_units[k]}".rstrip() for k in varying) \
            or f"set {p}"

    def _onset_point(self, p, event, eps_all, factor):
        """(strain [%], Δσ1) of a sliding onset, on the segment into the point where it was found."""
        k = event.step
        d = np.asarray(self.result.dsigma1, float)
        e = np.ma.filled(eps_all[p].astype(float), np.nan)
        d0, e0 = (0.0, 0.0) if k == 0 else (d[k - 1], e[k - 1])
        d1, e1 = d[k], e[k]
        target = event.values["dsigma1"]
        if not np.isfinite(e1) or d1 == d0:
            return 100.0 * e0, target / factor
        w = min(max((target - d0) / (d1 - d0), 0.0), 1.0)
        return 100.0 * (e0 + w * (e1 - e0)), target / factor

    def __repr__(self) -> str:
        sets = f", {self.P} parameter sets" if self.P > 1 else ""
        return f"<StressStrainCurve {self.test}, {self.dsigma1.size} points{sets}: {self.description}>"


CONTACT_UNITS = {"N": "N", "T": "N", "alpha": "m", "delta": "m", "slide": "m", "stick_radius": "m",
                 "state": "", "dissipated": "J"}


class ContactResponse:
    """One contact of two identical spheres driven through force points (``virtual_lab.contact``).

    Arrays over the points (SI): ``N``, ``T`` carried [N], ``alpha`` approach [m], ``delta``
    tangential displacement [m], ``slide`` [m], ``stick_radius`` [m], ``dissipated`` energy
    so far [J]; ``state`` names (``stick``, ``slip``, ``sliding``, ``open``); ``parameters``
    the material (``modulus`` [Pa], ``poisson``, ``friction`` [-], ``radius`` [m]);
    ``tangential`` the law.
    """

    def __init__(self, values: dict, parameters: dict, tangential: str):
        self.values = {k: (list(values[k]) if k == "state" else np.asarray(values[k], float)) for k in CONTACT_UNITS}
        self.parameters = dict(parameters)
        self.tangential = tangential
        for key, value in self.values.items():
            setattr(self, key, value)

    def rows(self) -> list[dict]:
        """Points as dicts with the keys of :data:`CONTACT_UNITS` (SI)."""
        n = len(self.values["state"])
        return [{k: (v[i] if k == "state" else float(v[i])) for k, v in self.values.items()} for i in range(n)]

    def to_pandas(self):
        """The points as a DataFrame, SI with the units in the column names (``N [N]``,
        ``alpha [m]``, ``dissipated [J]``, ...; ``state`` has none)."""
        import pandas as pd

        return pd.DataFrame({(f"{k} [{u}]" if u else k): self.values[k] for k, u in CONTACT_UNITS.items()})

    def plot(self, ax=None):
        """Tangential force T [N] against the tangential displacement δ [m] (the hysteresis loop);
        returns the matplotlib Axes (a new Figure's, without pyplot, when ``ax`` is None)."""
        if ax is None:
            from matplotlib.figure import Figure

            ax = Figure(figsize=(6.4, 4.4), layout="constrained").subplots()
        ax.plot(self.values["delta"], self.values["T"], marker=".")
        ax.set_xlabel("tangential displacement δ [m]")
        ax.set_ylabel("tangential force T [N]")
        ax.set_title(f"two identical spheres, {self.tangential}", fontsize=9)
        ax.grid(True, alpha=0.3)
        return ax

    def __repr__(self) -> str:
        return f"<ContactResponse {self.tangential}, {len(self.values['state'])} points>"
