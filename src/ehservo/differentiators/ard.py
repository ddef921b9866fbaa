"""The paper's adaptive robust differentiator (ARD), eqs. (2)-(6), order 2.

Structure, eq. (2), with s0 = z0 - f and s1 = z1 - v0 (eq. (3)):

    z0' = v0 = -lambda_0 |s0|^(2/3) sign(s0) + z1 - K0 s0
    z1' = v1 = -lambda_1 |s1|^(1/2) sign(s1) + z2 - K1 s1,    z2 = -integral(lambda_2 sign(s1))

z0, z1, z2 estimate f, f', f''. As in Levant's recursion, s1 = lambda_0 |s0|^(2/3) sign(s0) +
K0 s0 has the sign of s0, so all corrections are functions of e = s0.

Two adaptation laws (``adaptation=``):

``"paper"``: eqs. (2)-(5) as printed, explicit Euler at the sample rate: three independent
    gains with lambda_0' = g0 |s0|^(5/3), lambda_1' = g1 |s1|^(3/2),
    lambda_2' = g2 s1 integral(sign s1) (rates g_i = 1 as printed), acceleration output v1.
    Kept for reference: its gains only grow, their speed depends on the signal's units
    (see the repository page docs/paper-corrected.md, eq. (5)), and it needs the initial
    gains tuned to the signal.

``"adaptive"`` (default): the departures below, each needed to meet the unit-invariance, drift
    and discretisation requirements; every constant is dimensionless or in seconds, so the
    same defaults serve a signal in metres or millimetres (the algorithm is exactly
    scale-equivariant: multiplying x by c multiplies every estimate by c).

    1. One adapted Lipschitz estimate L drives the three gains with Levant's ratios,
       lambda_0 = 2 L^(1/3), lambda_1 = 1.5 L^(1/2), lambda_2 = 1.1 L, instead of three
       independent laws (5): the ratios are what makes the recursion converge.
    2. lambda_2 sits inside the integral (z2' = -lambda_2 sign(s1)); eq. (2) prints
       lambda_2 * integral(sign), which would rescale the acceleration estimate whenever the
       gain changes.
    3. Adaptation law, in log space so that its rates are in 1/s whatever the units:
       d ln L / dt = gamma (|m| - rho) + gamma_up [run >= n_run],
       where m is the running mean (time constant tau_m) of sign(s0). In sliding mode the
       mean of sign(s0) is -f'''/(1.1 L), so the first term holds L near |f'''| / (1.1 rho)
       and lets it decrease (no drift under noise: with noise the signs decorrelate, |m| < rho
       and L falls until the deterministic error shows again -- an equilibrium, not a ratchet).
       The second term is a fast catch-up: a run of n_run equal signs (rare under noise, about
       2^-(n_run-1) per sample if the signs were independent) means the estimate has lost
       the signal; L then grows at gamma_up and is re-initialised from the data: the part of
       |e| above ``jump_sigmas`` times the innovation RMS has built up over the run of
       duration T like L T^3 / 6, so L >= 6 (|e| - jump_sigmas sigma) / T^3.
    4. A floor L >= sigma / T_f^3, sigma being the running RMS (time constant tau_sigma) of the
       innovation e: the differentiator's time scale (sigma / L)^(1/3) never exceeds T_f, so
       after a long rest it can still catch a new motion within a few T_f. Optional user
       bounds L_min, L_max (projection).
    5. Start: the estimates hold the first sample until the signal first changes by |dx|; L
       then starts at |dx| / T_f^3 (a scale taken from the data, which makes the algorithm
       scale-equivariant). During a warm-up the slow rate gamma is multiplied by a factor that
       decays from W to 1 with time constant T_w from that first change (the role of the
       large initial covariance of a recursive least-squares estimator), so a start in the
       middle of a motion is forgotten within about a second. The estimates of a signal
       that starts in motion are poor during that second (their peak error is not bounded
       by the tests, which measure from t = 1 s).
    6. Discretisation: predictor-corrector form of the homogeneous explicit scheme (a
       variant of Livne-Levant's, :mod:`ehservo.differentiators.levant`): Taylor prediction
       between samples, correction with the new sample. Its discretisation error
       ~ L dt^(3-i) (discrete chattering of the sign term) stays below the noise-induced
       error as long as L dt^3 < eps, which the adaptation ensures (L settles where the
       deterministic error is comparable to the noise), so it neither chatters beyond the
       noise nor diverges at 1 kHz, and it needs no sub-steps (hence no staircase chasing
       between samples).
    Defaults were chosen once on the four sines and the quintic of the acceptance tests and
    checked on other signals (tests/differentiators/test_ard_accuracy.py): within 1.5x of the
    best fixed-gain Levant at bench noise and at 1 um noise, including a 50 mm move in 0.2 s
    after a rest. Known weaker cases (measured, not tested): a signal barely above the noise
    (1 mm sine with +-100 um noise: the floor of item 4 holds L at several times the best
    value, errors 2-3x the oracle's); sampling at 10 kHz (1.3-1.8x) and at 100 Hz (up to
    2.8x, the stretched time constants of :meth:`ARDParams.to_array` make the catch-up slower
    in seconds).
"""

from __future__ import annotations

import math
from dataclasses import asdict, dataclass

import numpy as np

from ..checks import check_fields
from ..fields import document_fields, quantity
from ._ard_kernels import (
    ARD_PARAM_NAMES,
    GAIN_STATE_INDICES,
    L_STATE_INDEX,
    STATE_SIZE,
    ard_run,
    ard_run_gains,
    ard_step,
    lambdas,
)
from ._base import (
    Differentiator,
    DifferentiatorState,
    _check_finite_output,
    check_scale_range,
    check_signal,
)
from .registry import register_method

__all__ = ["ARD", "ARDParams", "SPREAD_MIN", "X_MAX"]


@document_fields
@dataclass(frozen=True)
class ARDParams:
    """Parameters of the ARD. Times in s, rates in 1/s; the others are dimensionless.

    Each field declares its unit, range and meaning once (:func:`ehservo.fields.quantity`);
    ``U`` is the signal's unit. ``K0`` and ``K1`` default to 0: a linear term adds noise
    amplification and the sliding terms already converge.
    """

    adaptation: str = quantity("adaptive", unit=None, doc="adaptation law (module docstring)",
                               choices=("adaptive", "paper"))
    K0: float = quantity(0.0, unit="1/s", doc="linear convergence gain of s0 in eq. (2)",
                         bounds=(0, None))
    K1: float = quantity(0.0, unit="1/s", doc="linear convergence gain of s1 in eq. (2)",
                         bounds=(0, None))
    gamma: float = quantity(30.0, unit="1/s", doc="slow adaptation rate of ln L",
                            bounds=(0, None), strict="low")
    rho: float = quantity(0.3, unit="-", doc="target mean |sign(s0)|", bounds=(0, 1),
                          strict="both")
    tau_m: float = quantity(0.03, unit="s", doc="averaging time of sign(s0)",
                            bounds=(0, None), strict="low")
    gamma_up: float = quantity(50.0, unit="1/s", doc="catch-up growth rate of ln L",
                               bounds=(0, None), strict="low")
    n_run: int = quantity(8, unit="samples", doc="run of equal signs that triggers the "
                          "catch-up", bounds=(2, None), integer=True)
    T_f: float = quantity(0.03, unit="s", doc="longest time scale allowed to the "
                          "differentiator (floor L >= sigma / T_f^3)", bounds=(0, None),
                          strict="low")
    tau_sigma: float = quantity(0.5, unit="s", doc="averaging time of the innovation power",
                                bounds=(0, None), strict="low")
    warmup_factor: float = quantity(10.0, unit="-", doc="start-up multiplier of gamma "
                                    "(decays from warmup_factor to 1)", bounds=(1, None))
    T_w: float = quantity(0.3, unit="s", doc="time constant of the start-up multiplier's "
                          "decay", bounds=(0, None), strict="low")
    L_min: float = quantity(0.0, unit="U/s^3", doc="optional lower bound on L (0 = none)",
                            bounds=(0, None))
    L_max: float = quantity(0.0, unit="U/s^3", doc="optional upper bound on L (0 = none)",
                            bounds=(0, None))
    lambda0_init: float = quantity(2.0, unit="U^(1/3)/s", doc="paper mode only: initial gain "
                                   "lambda_0(0) of eq. (5)", bounds=(0, None))
    lambda1_init: float = quantity(1.5, unit="U^(1/2)/s^(3/2)", doc="paper mode only: initial "
                                   "gain lambda_1(0) of eq. (5)", bounds=(0, None))
    lambda2_init: float = quantity(1.1, unit="U/s^3", doc="paper mode only: initial gain "
                                   "lambda_2(0) of eq. (5)", bounds=(0, None))
    rates: tuple = quantity((1.0, 1.0, 1.0), unit="-", doc="paper mode only: the 3 adaptation "
                            "rates of eq. (5) (1, 1, 1 as printed)", bounds=(0, None))
    reference_dt: float = quantity(1e-3, unit="s", doc="sampling period the time constants "
                                   "are given for; a coarser dt stretches them by dt / "
                                   "reference_dt (to_array)", bounds=(0, None), strict="low")
    jump_sigmas: float = quantity(3.0, unit="-", doc="catch-up re-initialisation threshold, "
                                  "in innovation RMS (0 disables it)", bounds=(0, None))

    def __post_init__(self):
        if not isinstance(self.rates, tuple | list) or len(self.rates) != 3:
            raise ValueError(f"ARDParams.rates must have 3 entries, got {self.rates!r}")
        check_fields(self)
        if self.L_max and self.L_min > self.L_max:
            raise ValueError(f"ARDParams.L_min ({self.L_min}) exceeds L_max ({self.L_max})")

    def to_array(self, dt: float) -> np.ndarray:
        """Flat float64 parameter vector for the kernels, layout ``ARD_PARAM_NAMES``.

        The time constants are meant for sampling at ``reference_dt`` or faster; for a
        coarser ``dt`` every time is multiplied and every rate divided by
        ``dt / reference_dt``, so that each still spans the same number of samples (the
        ARD is then time-scale equivariant: the same samples give derivative estimates that
        scale as dt^-i).
        """
        k = max(1.0, dt / self.reference_dt)
        tau_m, tau_s, T_w, T_f = (k * self.tau_m, k * self.tau_sigma, k * self.T_w,
                                  k * self.T_f)
        if not (math.isfinite(k) and math.isfinite(T_f**3 if T_f < 1e100 else math.inf)
                and math.isfinite(tau_s) and math.isfinite(T_w)):
            raise ValueError(
                f"ARD reference_dt = {self.reference_dt:g} s is so much shorter than dt = "
                f"{dt:g} s that the stretched time constants (x {k:.3g}) leave the float "
                "range; give a reference_dt closer to dt")
        gamma, gamma_up = self.gamma / k, self.gamma_up / k
        for name, tau in (("tau_m", tau_m), ("tau_sigma", tau_s), ("T_w", T_w)):
            if dt >= tau:
                raise ValueError(f"ARD {name} ({tau:g} s) must exceed the sampling period "
                                 f"dt = {dt:g} s")
        if gamma_up * dt >= 1.0 or gamma * self.warmup_factor * dt >= 1.0:
            raise ValueError(f"ARD adaptation rates too large for dt = {dt:g} s "
                             "(gamma_up * dt and gamma * warmup_factor * dt must be < 1)")
        values = {
            "dt": dt, "law": 0.0 if self.adaptation == "adaptive" else 1.0, "K0": self.K0,
            "K1": self.K1, "gamma": gamma, "rho": self.rho, "tau_m": tau_m,
            "gamma_up": gamma_up, "n_run": float(self.n_run), "T_f": T_f,
            "tau_sigma": tau_s, "warmup_factor": self.warmup_factor, "T_w": T_w,
            "L_min": self.L_min, "L_max": self.L_max, "lambda0_init": self.lambda0_init,
            "lambda1_init": self.lambda1_init, "lambda2_init": self.lambda2_init,
            "rate0": self.rates[0], "rate1": self.rates[1], "rate2": self.rates[2],
            "dt_over_tau_m": dt / tau_m, "dt_over_tau_sigma": dt / tau_s,
            "warmup_decay": 1.0 - dt / T_w, "T_f3": T_f**3, "jump_sigmas": self.jump_sigmas,
        }
        return np.array([float(values[n]) for n in ARD_PARAM_NAMES])


#: largest sample magnitude |x| accepted by :class:`ARD` [signal units]. The ARD squares its
#: innovations (running innovation power): for the estimates to scale exactly with the signal
#: those squares must stay normal float64 numbers (below ~1.8e308, i.e. |e| < 1.3e154);
#: 1e150 leaves a margin of 1e4 (measured: exact to rounding at |x| = 1e155, 98 % wrong at
#: 1e157).
X_MAX = 1e150
#: smallest non-zero variation (max - min over one ``run`` call, per channel) accepted by
#: :class:`ARD` [signal units]: the squared innovations must stay above the subnormal range
#: (~2.2e-308, |e| > 1.5e-154) even for innovations 1e-24 of the variation (measured:
#: exact to 1e-13 at a variation of 2e-152, 35 % wrong at 2e-161).
SPREAD_MIN = 1e-130


@register_method("ard", max_order=2, loop_kind=ard_step,
                 options=("params", *ARDParams.__dataclass_fields__),
                 summary="the paper's adaptive robust differentiator (f, f', f''), needs no L",
                 c_emitter="ehservo.export._ard_c:ard_module")
class ARD(Differentiator):
    """Adaptive robust differentiator of the paper (eqs. (2)-(6)): f, f', f'' without L.

    Valid input range: ``|x| <= X_MAX`` (1e150) and, within one :meth:`run` call, a variation
    ``max(x) - min(x)`` that is zero or ``>= SPREAD_MIN`` (1e-130), in any unit. Inside it the
    adaptive law is exactly scale-equivariant (``run(c * x) == c * run(x)`` to rounding);
    outside it the squared innovations would overflow or turn subnormal, so such input is
    refused with a ``ValueError`` naming the argument instead of giving silently wrong
    estimates. Rescale (change the unit) to differentiate such signals.

    Parameters
    ----------
    dt : float
        Sampling period [s].
    params : ARDParams, optional
        All tuning; defaults need no knowledge of the signal (its units, amplitude or
        frequency).
    **overrides
        Fields of :class:`ARDParams` to change, e.g. ``ARD(1e-3, adaptation="paper")``.

    Examples
    --------
    >>> import numpy as np
    >>> t = np.arange(0, 3, 1e-3)
    >>> z = ARD(dt=1e-3).run(0.1 * np.sin(np.pi * t))   # (3000, 3): m, m/s, m/s^2
    >>> v = 0.1 * np.pi * np.cos(np.pi * t)               # true velocity [m/s]
    >>> bool(np.abs(z[t >= 1, 1] - v[t >= 1]).max() < 1e-4)   # after 1 s of adaptation
    True
    """

    order = 2
    _state_size = STATE_SIZE
    _step_kernel = staticmethod(ard_step)
    _run_kernel = staticmethod(ard_run)

    def __init__(self, dt: float, params: ARDParams | None = None, **overrides):
        base = params if params is not None else ARDParams()
        if overrides:
            unknown = set(overrides) - set(asdict(base))
            if unknown:
                raise ValueError(
                    f"unknown ARD option(s) {sorted(unknown)}; valid: {sorted(asdict(base))}"
                )
            base = ARDParams(**{**asdict(base), **overrides})
        self.params = base
        super().__init__(dt)
        self._params = base.to_array(self.dt)

    def _check_range(self, x: np.ndarray, name: str) -> None:
        check_scale_range(x, name, what="the ARD", x_max=X_MAX, spread_min=SPREAD_MIN)

    def step(self, x_k: float) -> np.ndarray:
        """Process one sample (see :meth:`Differentiator.step`); ``|x_k|`` must not exceed
        :data:`X_MAX`."""
        if isinstance(x_k, (int, float, np.integer, np.floating)) and not isinstance(
                x_k, (bool, np.bool_)) and math.isfinite(x_k) and abs(x_k) > X_MAX:
            self._check_range(np.array([float(x_k)]), "sample x_k")
        return super().step(x_k)

    def run(self, x, state: np.ndarray | None = None, return_state: bool = False):
        """Differentiate an array (see :meth:`Differentiator.run`).

        Raises
        ------
        ValueError
            Also if ``|x|`` exceeds :data:`X_MAX` or a channel's variation (max - min) in
            this call is non-zero but below :data:`SPREAD_MIN`: outside these bounds the
            estimates would silently lose the scale-equivariance (the message names ``x``).
        """
        xa = check_signal(x)
        self._check_range(xa, "x")
        return super().run(xa, state=state, return_state=return_state)

    def gains(self, state: np.ndarray | None = None) -> np.ndarray:
        """Current gains lambda_0, lambda_1, lambda_2 (of :meth:`step`'s state or ``state``)."""
        st = self._state if state is None else np.asarray(state)
        if self.params.adaptation == "paper":
            return np.asarray(st)[list(GAIN_STATE_INDICES)].copy()
        return np.array(lambdas.py_func(st[L_STATE_INDEX]))

    def run_with_gains(self, x, state: np.ndarray | None = None):
        """Like :meth:`run` for 1-D ``x``, returning ``(z, gains, final_state)``.

        ``gains`` has shape (N, 3): lambda_0, lambda_1, lambda_2 after each sample.
        """
        x = check_signal(x)
        if x.ndim != 1:
            raise ValueError("run_with_gains takes a 1-D signal")
        self._check_range(x, "x")
        st = self._prepare_state(state)
        z = np.empty((x.shape[0], 3))
        g = np.empty((x.shape[0], 3))
        ard_run_gains(x, st, self._params, z, g)
        _check_finite_output(z, repr(self))
        return z, g, DifferentiatorState.wrap(st, self._made_by(None))

    def _layout_options(self) -> tuple:
        # the two laws lay their state out differently (module docstring)
        return (("adaptation", self.params.adaptation),)

    def __repr__(self) -> str:
        return f"ARD(dt={self.dt!r}, adaptation={self.params.adaptation!r})"
