"""Co-simulation of a controller FMU and a plant FMU in FMPy: the closed loop of
:func:`ehservo.simulate` with both halves replaced by FMUs.

:func:`cosimulate` is the master: every period dt it reads the plant FMU's outputs, passes
them through the same sensors as ``simulate`` (the same seeded noise draws and ADC of
:class:`ehservo.plant.Sensors`, so the runs are comparable sample by sample), sets the
controller FMU's inputs, steps it, hands its ``u`` to the plant FMU and steps that
(sequential, "Gauss-Seidel" coupling: u_k acts on [t_k, t_k+1), as in ``simulate``).
"""

from __future__ import annotations

import numpy as np

from ..checks import MAX_DURATION_S, check_dt, check_positive
from ..plant import BenchParams, SensorParams, Sensors
from ..plant.sensors import adc_quantise

__all__ = ["FmuSlave", "cosimulate"]


class FmuSlave:
    """An FMU for co-simulation loaded with FMPy (FMI 2.0 or 3.0), by variable name.

    Parameters
    ----------
    path : str or Path
        The ``.fmu`` file.
    name : str
        Instance name.
    start : dict, optional
        Parameter values by variable name, set before initialisation.
    """

    def __init__(self, path, name="fmu", start=None):
        from fmpy import extract, read_model_description

        self.md = read_model_description(str(path))
        self._dir = extract(str(path))
        self.vr = {v.name: v.valueReference for v in self.md.modelVariables}
        ident = self.md.coSimulation.modelIdentifier
        self.v3 = self.md.fmiVersion.startswith("3")
        if self.v3:
            from fmpy.fmi3 import FMU3Slave

            self.fmu = FMU3Slave(guid=self.md.guid, unzipDirectory=self._dir,
                                 modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate()
            self.fmu.enterInitializationMode(startTime=0.0)
        else:
            from fmpy.fmi2 import FMU2Slave

            self.fmu = FMU2Slave(guid=self.md.guid, unzipDirectory=self._dir,
                                 modelIdentifier=ident, instanceName=name)
            self.fmu.instantiate()
            self.fmu.setupExperiment(startTime=0.0)
            self.fmu.enterInitializationMode()
        types = {v.name: v.type for v in self.md.modelVariables}
        try:
            for k, val in (start or {}).items():
                if types[k] in ("Integer", "Int32"):
                    setter = self.fmu.setInt32 if self.v3 else self.fmu.setInteger
                    setter([self.vr[k]], [int(val)])
                else:
                    self.set({k: val})
            self.fmu.exitInitializationMode()
        except Exception:
            self.fmu.freeInstance()
            import shutil

            shutil.rmtree(self._dir, ignore_errors=True)
            raise

    def set(self, values: dict) -> None:
        """Set real variables by name."""
        refs = [self.vr[k] for k in values]
        vals = [float(v) for v in values.values()]
        (self.fmu.setFloat64 if self.v3 else self.fmu.setReal)(refs, vals)

    def get(self, names) -> list:
        """Real variables by name."""
        refs = [self.vr[k] for k in names]
        return list((self.fmu.getFloat64 if self.v3 else self.fmu.getReal)(refs))

    def step(self, t: float, h: float) -> None:
        self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    def close(self) -> None:
        import shutil

        self.fmu.terminate()
        self.fmu.freeInstance()
        shutil.rmtree(self._dir, ignore_errors=True)


def cosimulate(controller_fmu, plant_fmu, trajectory, *, duration=None, seed=0,
               plant_params=None, sensor_params=None, dt=1e-3):
    """Run a controller FMU (a law with its differentiator inside) against a plant FMU.

    Parameters
    ----------
    controller_fmu : str or Path
        FMU with inputs ``y_d, v_d, a_d, j_d, y, p1, p2, pP, pT`` and output ``u``
        (``export_fmu(controller=..., method=...)``).
    plant_fmu : str or Path
        The plant FMU (``export_fmu(plant=...)``), started at rest at ``y_d(0)``.
    trajectory : object
        ``evaluate(t) -> (y_d, v_d, a_d, j_d)`` [m, m/s, m/s^2, m/s^3] and ``t_end`` [s].
    duration : float, optional
        Simulated time [s] (default ``trajectory.t_end``).
    seed : int
        Sensor-noise seed: the draws of ``simulate(..., seed=seed)``.
    plant_params : BenchParams, optional
        The bench the plant FMU was exported from (for the sensors' true pP, pT and ranges).
    sensor_params : SensorParams, optional
        The sensors (default: the paper's).
    dt : float
        Control period [s], the controller FMU's sampling period.

    Returns
    -------
    dict of numpy.ndarray
        ``t`` [s] and, at each t_k, ``y`` [m], ``v`` [m/s], ``a`` [m/s^2], ``p1``, ``p2``
        [Pa] (the plant FMU's outputs), ``y_meas`` [m], ``u`` [-] and ``y_ref`` [m].
    """
    plant = BenchParams() if plant_params is None else plant_params
    dt = check_dt(dt)
    if duration is None:
        duration = trajectory.t_end
    duration = check_positive("duration", duration)
    if duration > MAX_DURATION_S:  # simulate's cap (the records grow with it)
        raise ValueError(f"duration {duration:g} s is longer than {MAX_DURATION_S:g} s, the "
                         "longest run simulate accepts")
    n = int(round(duration / dt)) + 1
    t = np.arange(n) * dt
    ref = np.column_stack(trajectory.evaluate(t))
    sensors = Sensors(plant, seed, sensor_params or SensorParams())
    noise = sensors.noise_block(n)
    adc = sensors.adc_array()
    bits = float(sensors.sp.adc_bits)
    ctrl = FmuSlave(controller_fmu, "controller")
    pl = FmuSlave(plant_fmu, "plant", start={"plant.y0": float(ref[0, 0])})
    rec = {k: np.full(n, np.nan) for k in ("y", "v", "a", "p1", "p2", "y_meas", "u")}
    try:
        for k in range(n):
            y, v, a, p1, p2 = pl.get(["y", "v", "a", "p1", "p2"])
            meas = [adc_quantise(val + noise[k, j], adc[j, 0], adc[j, 1], bits)
                    for j, val in enumerate((y, p1, p2, plant.pP, plant.pT))]
            ctrl.set({"y_d": ref[k, 0], "v_d": ref[k, 1], "a_d": ref[k, 2], "j_d": ref[k, 3],
                      "y": meas[0], "p1": meas[1], "p2": meas[2], "pP": meas[3],
                      "pT": meas[4]})
            ctrl.step(t[k], dt)
            (u,) = ctrl.get(["u"])
            for name, val in zip(("y", "v", "a", "p1", "p2", "y_meas", "u"),
                                 (y, v, a, p1, p2, meas[0], u), strict=True):
                rec[name][k] = val
            pl.set({"u": u})
            pl.step(t[k], dt)
    finally:
        ctrl.close()
        pl.close()
    return {"t": t, "y_ref": ref[:, 0], **rec}
