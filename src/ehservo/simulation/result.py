"""Result of a closed-loop simulation (python-control style: arrays plus .to_pandas/.plot)."""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["SimulationResult"]


@dataclass
class SimulationResult:
    """Time series of one closed-loop run, sampled at the control ticks (SI units).

    Attributes
    ----------
    t : numpy.ndarray
        Shape (N,), tick times [s]. Every series below has this shape.
    y : numpy.ndarray
        True position [m].
    v : numpy.ndarray
        True velocity [m/s].
    a : numpy.ndarray
        True acceleration [m/s^2].
    p1 : numpy.ndarray
        True chamber-1 pressure [Pa].
    p2 : numpy.ndarray
        True chamber-2 pressure [Pa].
    y_meas : numpy.ndarray
        Position sensor reading [m].
    p1_meas : numpy.ndarray
        Chamber-1 pressure sensor reading [Pa].
    p2_meas : numpy.ndarray
        Chamber-2 pressure sensor reading [Pa].
    y_hat : numpy.ndarray
        Differentiator's position estimate [m].
    v_hat : numpy.ndarray
        Differentiator's velocity estimate [m/s].
    a_hat : numpy.ndarray
        Differentiator's acceleration estimate [m/s^2].
    u : numpy.ndarray
        Valve input applied on [t_k, t_(k+1)) (normalised, -).
    y_ref : numpy.ndarray
        Reference position [m].
    v_ref : numpy.ndarray
        Reference velocity [m/s].
    a_ref : numpy.ndarray
        Reference acceleration [m/s^2].
    jerk_ref : numpy.ndarray
        Reference jerk [m/s^3].
    metrics : dict
        Metrics of the run (see :func:`ehservo.simulation.compute_metrics`).
    config : dict
        The run's settings.
    estimates : dict
        The law's on-line estimates at each tick (the values it used on that tick), name ->
        array of shape (N,): for ``adaptive_robust`` ``"R_scale"`` (bench valve gain over the
        model's, -) and ``"u_offset"`` (valve-input offset, fraction of rated input); empty
        for a law that adapts nothing.
    estimate_units : dict
        name -> unit of each entry of ``estimates``.
    estimator_fault : str or None
        Why an estimate was flagged as a fault (its time, value and the physical bound it
        exceeds; :mod:`ehservo.simulation.faults`), None without a fault.
    """

    t: np.ndarray
    y: np.ndarray
    v: np.ndarray
    a: np.ndarray
    p1: np.ndarray
    p2: np.ndarray
    y_meas: np.ndarray
    p1_meas: np.ndarray
    p2_meas: np.ndarray
    y_hat: np.ndarray
    v_hat: np.ndarray
    a_hat: np.ndarray
    u: np.ndarray
    y_ref: np.ndarray
    v_ref: np.ndarray
    a_ref: np.ndarray
    jerk_ref: np.ndarray
    metrics: dict = field(default_factory=dict)
    config: dict = field(default_factory=dict)
    estimates: dict = field(default_factory=dict)
    estimate_units: dict = field(default_factory=dict)
    estimator_fault: str | None = None

    _SERIES = ("t", "y_ref", "y", "y_meas", "y_hat", "v_ref", "v", "v_hat", "a_ref", "a",
               "a_hat", "jerk_ref", "p1", "p2", "p1_meas", "p2_meas", "u")

    #: unit of every series (SI)
    UNITS = {"t": "s", "y_ref": "m", "y": "m", "y_meas": "m", "y_hat": "m", "v_ref": "m/s",
             "v": "m/s", "v_hat": "m/s", "a_ref": "m/s^2", "a": "m/s^2", "a_hat": "m/s^2",
             "jerk_ref": "m/s^3", "p1": "Pa", "p2": "Pa", "p1_meas": "Pa", "p2_meas": "Pa",
             "u": "-"}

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
        ax[0].plot(t, self.y_ref * 1e3, "k--", lw=1, label="desired")
        ax[0].plot(t, self.y * 1e3, lw=0.8, label="position")
        ax[0].set_ylabel("position [mm]")
        ax[1].plot(t, self.error * 1e3, lw=0.8)
        ax[1].set_ylabel("error [mm]")
        ax[2].plot(t, self.v_hat * 1e3, lw=0.6, label="estimated")
        ax[2].plot(t, self.v * 1e3, "k--", lw=0.8, label="true")
        ax[2].set_ylabel("velocity [mm/s]")
        ax[3].plot(t, self.a_hat * 1e3, lw=0.6, label="estimated")
        ax[3].plot(t, self.a * 1e3, "k--", lw=0.8, label="true")
        ax[3].set_ylabel("acceleration [mm/s$^2$]")
        ax[4].plot(t, self.u, lw=0.6)
        ax[4].set_ylabel("valve input u [-]")
        ax[4].set_xlabel("time [s]")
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
