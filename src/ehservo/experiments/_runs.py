"""The closed-loop runs of one ``ehservo paper`` command, each simulated once.

Several studies of the command run the same closed loop: the headline runs are also seed 0
of the seed study, cells of the law grid (``studies.laws``) and, on the typical bench, the
imperfection study's runs. :class:`RunCache` is :func:`ehservo.simulate` for them: a call
with the same trajectory object, controller and differentiator names, seed, plant and model
parameters as an earlier one returns that call's result (``simulate`` is deterministic, so
the numbers are the same to the last bit). Calls with controller or differentiator objects,
or with other options, are simulated every time.
"""

from __future__ import annotations

import threading

from ..simulation import simulate

__all__ = ["RunCache"]

_KEYED = frozenset({"seed", "plant_params", "model_params"})


class RunCache:
    """:func:`ehservo.simulate`, with repeated calls answered from the first one's result.

    The results are shared between the callers: read them, do not modify them.
    """

    def __init__(self):
        self._runs: dict = {}
        self._lock = threading.Lock()
        self.hits = 0  # calls answered from an earlier result

    def __call__(self, trajectory, controller="backstepping", differentiator="ard", **kwargs):
        if not (isinstance(controller, str) and isinstance(differentiator, str)
                and _KEYED.issuperset(kwargs)):
            return simulate(trajectory, controller, differentiator, **kwargs)
        # the trajectory by identity (it is kept alive in the entry, so its id is not reused)
        key = (id(trajectory), controller, differentiator, kwargs.get("seed", 0),
               kwargs.get("plant_params"), kwargs.get("model_params"))
        with self._lock:
            hit = self._runs.get(key)
            if hit is not None and hit[0] is trajectory:
                self.hits += 1
                return hit[1]
        result = simulate(trajectory, controller, differentiator, **kwargs)
        with self._lock:
            self._runs[key] = (trajectory, result)
        return result
