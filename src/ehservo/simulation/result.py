"""Result of a closed-loop simulation (python-control style: arrays plus .to_pandas/.plot)."""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass

import numpy as np

from ..fields import document_fields, quantity

__all__ = ["REC_COLUMNS", "SERIES_UNITS", "SimulationResult", "signal_unit"]


#: SI unit -> (factor, unit shown) of the plots' axes (lengths in mm)
_PLOT_UNITS = {"m": (1e3, "mm"), "m/s": (1e3, "mm/s"), "m/s^2": (1e3, "mm/s$^2$")}


def _display(unit: str) -> tuple:
    """(factor, label) turning a series in ``unit`` into the plots' axis unit."""
    return _PLOT_UNITS.get(unit, (1.0, unit))


def _recorded(unit: str, doc: str):
    """A series the compiled loop writes into its record array (:data:`REC_COLUMNS`)."""
    return quantity(unit=unit, doc=doc, metadata={"recorded": True})


@document_fields
@dataclass
class SimulationResult:
    """Time series of one closed-loop run, sampled at the control ticks (SI units).

    Each series is an array of shape (N,) and declares its unit and meaning once
    (:func:`ehservo.fields.quantity`): :data:`UNITS`, :meth:`to_pandas`, :meth:`plot` and the
    compiled loop's record layout (:data:`REC_COLUMNS`, the series marked ``recorded``) read
    that declaration.
    """

    t: np.ndarray = quantity(unit="s", doc="tick times")
    y: np.ndarray = _recorded("m", "true position")
    v: np.ndarray = _recorded("m/s", "true velocity")
    a: np.ndarray = _recorded("m/s^2", "true acceleration")
    p1: np.ndarray = _recorded("Pa", "true chamber-1 pressure")
    p2: np.ndarray = _recorded("Pa", "true chamber-2 pressure")
    y_meas: np.ndarray = _recorded("m", "position sensor reading")
    p1_meas: np.ndarray = _recorded("Pa", "chamber-1 pressure sensor reading")
    p2_meas: np.ndarray = _recorded("Pa", "chamber-2 pressure sensor reading")
    y_hat: np.ndarray = _recorded("m", "differentiator's position estimate")
    v_hat: np.ndarray = _recorded("m/s", "differentiator's velocity estimate")
    a_hat: np.ndarray = _recorded("m/s^2", "differentiator's acceleration estimate")
    u: np.ndarray = _recorded("-", "valve input applied on [t_k, t_(k+1)), normalised")
    y_ref: np.ndarray = quantity(unit="m", doc="reference position")
    v_ref: np.ndarray = quantity(unit="m/s", doc="reference velocity")
    a_ref: np.ndarray = quantity(unit="m/s^2", doc="reference acceleration")
    jerk_ref: np.ndarray = quantity(unit="m/s^3", doc="reference jerk")
    metrics: dict = quantity(unit=None, doc="metrics of the run (see "
                             "ehservo.simulation.compute_metrics)", default_factory=dict)
    config: dict = quantity(unit=None, doc="the run's settings", default_factory=dict)
    estimates: dict = quantity(unit=None, doc="the law's on-line estimates at each tick (the "
                               "values it used on that tick), name -> array of shape (N,): for "
                               "adaptive_robust 'R_scale' (bench valve gain over the model's) "
                               "and 'u_offset' (valve-input offset, fraction of rated input); "
                               "empty for a law that adapts nothing", default_factory=dict)
    estimate_units: dict = quantity(unit=None, doc="name -> unit of each entry of estimates",
                                    default_factory=dict)
    estimator_fault: str | None = quantity(None, unit=None, doc="why an estimate was flagged "
                                           "as a fault (its time, value and the physical bound "
                                           "it exceeds; ehservo.simulation.faults), None "
                                           "without a fault", optional=True)

    #: column order of :meth:`to_dict` and :meth:`to_pandas` (each quantity next to its
    #: reference, measurement and estimate)
    _SERIES = ("t", "y_ref", "y", "y_meas", "y_hat", "v_ref", "v", "v_hat", "a_ref", "a",
               "a_hat", "jerk_ref", "p1", "p2", "p1_meas", "p2_meas", "u")

    @property
    def error(self) -> np.ndarray:
        """Position error y - y_ref [m]."""
        return self.y - self.y_ref

    def to_dict(self) -> dict:
        """The time series as a dict of 1-D arrays (SI units)."""
        return {k: getattr(self, k) for k in self._SERIES}

    def to_pandas(self, *, units_in_names: bool = False):
        """The time series as a ``pandas.DataFrame`` indexed by t [s] (needs pandas).

        Parameters
        ----------
        units_in_names : bool
            If True, columns are named ``"y [m]"``, ``"v [m/s]"``, ...; by default they keep
            the attribute names (``"y"``, ``"v"``) and the units are in ``attrs``.

        Returns
        -------
        pandas.DataFrame
            One row per tick. ``attrs["units"]``: column -> SI unit (index ``t`` in s);
            ``attrs["metrics"]``: the run's metrics; ``attrs["config"]``: its configuration.
        """
        try:
            import pandas as pd
        except ImportError as exc:  # pragma: no cover - depends on the environment
            raise ImportError("to_pandas() needs pandas: pip install pandas") from exc
        d = self.to_dict()
        units = dict(self.UNITS)
        for k, v in self.estimates.items():  # the law's estimates, after the series
            d[k] = v
            units[k] = self.estimate_units.get(k, "-")
        name = (lambda k: f"{k} [{units[k]}]") if units_in_names else (lambda k: k)
        df = pd.DataFrame({name(k): v for k, v in d.items()}).set_index(name("t"))
        df.attrs["units"] = {name(k): units[k] for k in d}
        df.attrs["metrics"] = dict(self.metrics)
        df.attrs["config"] = dict(self.config)
        return df

    def plot(self, path=None, title=None, *, ax=None):
        """Five panels: position and reference, error, velocity and acceleration (true and
        estimated), valve input; axes in mm, mm/s, mm/s^2, s.

        Parameters
        ----------
        path : str or pathlib.Path, optional
            Image file to write (format from the suffix); None: not saved.
        title : str, optional
            Figure title.
        ax : sequence of matplotlib.axes.Axes, optional
            Five axes to draw into (position, error, velocity, acceleration, valve input);
            None makes a new figure.

        Returns
        -------
        matplotlib.figure.Figure
            The figure (of ``ax[0]`` when ``ax`` is given).
        """
        own = ax is None
        if own:
            import matplotlib

            if path is not None:
                matplotlib.use("Agg", force=False)
            import matplotlib.pyplot as plt

            fig, ax = plt.subplots(5, 1, figsize=(9, 11), sharex=True)
        else:
            ax = list(np.ravel(ax))
            if len(ax) < 5:
                raise ValueError(f"ax: 5 axes needed (one per panel), got {len(ax)}")
            fig = ax[0].figure
        t = self.t
        ky, ly = _display(SERIES_UNITS["y"])
        kv, lv = _display(SERIES_UNITS["v"])
        ka, la = _display(SERIES_UNITS["a"])
        ku, lu = _display(SERIES_UNITS["u"])
        ax[0].plot(t, self.y_ref * ky, "k--", lw=1, label="desired")
        ax[0].plot(t, self.y * ky, lw=0.8, label="position")
        ax[0].set_ylabel(f"position [{ly}]")
        ax[1].plot(t, self.error * ky, lw=0.8)
        ax[1].set_ylabel(f"error [{ly}]")
        ax[2].plot(t, self.v_hat * kv, lw=0.6, label="estimated")
        ax[2].plot(t, self.v * kv, "k--", lw=0.8, label="true")
        ax[2].set_ylabel(f"velocity [{lv}]")
        ax[3].plot(t, self.a_hat * ka, lw=0.6, label="estimated")
        ax[3].plot(t, self.a * ka, "k--", lw=0.8, label="true")
        ax[3].set_ylabel(f"acceleration [{la}]")
        ax[4].plot(t, self.u * ku, lw=0.6)
        ax[4].set_ylabel(f"valve input u [{lu}]")
        ax[4].set_xlabel(f"time [{_display(SERIES_UNITS['t'])[1]}]")
        for a in (ax[0], ax[2], ax[3]):
            a.legend(loc="upper right", fontsize=8)
        for a in ax:
            a.grid(alpha=0.3)
        if title:
            fig.suptitle(title)
        if own:
            fig.tight_layout()
        if path is not None:
            fig.savefig(path, dpi=110)
            if own:
                plt.close(fig)
        return fig


#: unit of every series of :class:`SimulationResult` (SI), from the fields' declarations
SERIES_UNITS = {f.name: f.metadata["unit"] for f in dataclasses.fields(SimulationResult)
                if f.metadata.get("unit") is not None}
SimulationResult.UNITS = SERIES_UNITS
#: columns of the record array of the compiled loop (``simulation._kernels.closed_loop``), in
#: the fields' order: the series declared ``recorded``
REC_COLUMNS = tuple(f.name for f in dataclasses.fields(SimulationResult)
                    if f.metadata.get("recorded"))
if set(SimulationResult._SERIES) != set(SERIES_UNITS):  # pragma: no cover - a declaration bug
    raise ImportError("SimulationResult._SERIES must list every series once")


#: a law input's name -> the series of :class:`SimulationResult` it is (the references)
_SIGNAL_SERIES = {"y_d": "y_ref", "v_d": "v_ref", "a_d": "a_ref", "j_d": "jerk_ref"}


def signal_unit(name: str) -> str:
    """SI unit of a signal of the loop, read from the declaration that holds it.

    Parameters
    ----------
    name : str
        A series of :class:`SimulationResult` (``"y"``, ``"p1"``, ``"v_hat"``), a law input
        (``"y_d"``, ``"j_d"``: the reference series) or a bench quantity declared by
        :class:`ehservo.plant.BenchParams` (``"pP"``, ``"pT"``).

    Returns
    -------
    str
        The declared unit (``"m"``, ``"Pa"``).

    Raises
    ------
    KeyError
        When no declaration holds ``name``.
    """
    from ..fields import field_unit
    from ..plant.params import BenchParams

    unit = (field_unit(SimulationResult, _SIGNAL_SERIES.get(name, name))
            or field_unit(BenchParams, name))
    if unit is None:
        raise KeyError(f"no declared unit for signal {name!r}")
    return unit
