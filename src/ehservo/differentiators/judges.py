"""Judges of derivative estimates without ground truth: a zero-phase offline reference
(Savitzky-Golay), the lag against it, the noise of an estimate and how well the velocity
integrates back to the signal. Used by :func:`ehservo.differentiators.compare`."""

from __future__ import annotations

import numpy as np

__all__ = [
    "DEFAULT_REF_WINDOW",
    "L_SAFETY",
    "REF_POLYORDER",
    "estimate_L",
    "highpass_rms",
    "integration_residual_rms",
    "judge",
    "lag_match",
    "reference_description",
    "savgol_reference",
    "xcorr_lag",
]

#: polynomial order of the Savitzky-Golay reference (3, so that f''' is available for L)
REF_POLYORDER = 3
#: default window of the Savitzky-Golay reference [samples] (31 ms at 1 kHz)
DEFAULT_REF_WINDOW = 31
#: L estimated = L_SAFETY * max |f^(order+1)| of the reference
L_SAFETY = 2.0


def savgol_reference(x: np.ndarray, dt: float, window: int) -> np.ndarray:
    """Zero-phase offline reference: Savitzky-Golay fit (cubic, ``window`` samples, edges by
    polynomial fit) and its derivatives.

    Parameters
    ----------
    x : numpy.ndarray, shape (N,)
        Samples [U], N >= ``window``.
    dt : float
        Sampling period [s].
    window : int
        Odd window length [samples], > 3.

    Returns
    -------
    numpy.ndarray, shape (N, 4)
        Columns f [U], f' [U/s], f'' [U/s^2], f''' [U/s^3].
    """
    from scipy.signal import savgol_filter

    return np.column_stack(
        [
            savgol_filter(x, window, REF_POLYORDER, deriv=j, delta=dt, mode="interp")
            for j in range(REF_POLYORDER + 1)
        ]
    )


def reference_description(window: int, dt: float) -> str:
    """Human-readable description of :func:`savgol_reference`.

    Parameters
    ----------
    window : int
        Reference window [samples].
    dt : float
        Sampling period [s].

    Returns
    -------
    str
        One line naming the filter, its window in samples and seconds.
    """
    return (
        f"Savitzky-Golay reference (zero-phase, cubic, window {window} samples = "
        f"{window * dt:.4g} s; scipy.signal.savgol_filter deriv=0..3)"
    )


def estimate_L(ref: np.ndarray, order: int, safety: float = L_SAFETY) -> float:
    """Lipschitz constant of f^(order) estimated from the reference.

    Parameters
    ----------
    ref : numpy.ndarray, shape (N, 4)
        :func:`savgol_reference` of the signal (f and its first three derivatives).
    order : int
        Order n of the differentiator; L bounds |f^(n+1)|.
    safety : float
        Factor on the reference's maximum.

    Returns
    -------
    float
        ``safety * max |f^(order+1)|`` [U/s^(order+1)].

    Raises
    ------
    ValueError
        If the reference lacks that derivative or it is zero (the message asks for L).
    """
    if order + 1 >= ref.shape[1]:
        raise ValueError(
            f"cannot estimate L for order {order} (the reference has derivatives up to "
            f"{ref.shape[1] - 1}); give L"
        )
    L = safety * float(np.max(np.abs(ref[:, order + 1])))
    if not np.isfinite(L) or L <= 0.0:
        raise ValueError("the reference derivative is zero, cannot estimate L; give L")
    return L


def highpass_rms(e: np.ndarray, window: int) -> float:
    """RMS of the high-pass part of an estimate (its noise).

    Parameters
    ----------
    e : numpy.ndarray, shape (N,)
        An estimate (any unit).
    window : int
        Odd smoothing window [samples], <= N.

    Returns
    -------
    float
        RMS of ``e`` minus its own zero-phase Savitzky-Golay smoothing (cubic, ``window``
        samples) [unit of e]; NaN if ``e`` is not finite.
    """
    from scipy.signal import savgol_filter

    if not np.all(np.isfinite(e)):
        return float("nan")
    hp = e - savgol_filter(e, window, REF_POLYORDER, mode="interp")
    return float(np.sqrt(np.mean(hp**2)))


def xcorr_lag(e: np.ndarray, ref: np.ndarray, max_lag: int, trim: int = 0) -> float:
    """Delay of ``e`` behind ``ref``; see :func:`lag_match`.

    Parameters
    ----------
    e : numpy.ndarray, shape (N,)
        The estimate.
    ref : numpy.ndarray, shape (N,)
        The reference (same unit).
    max_lag : int
        Largest lag searched [samples].
    trim : int
        Samples left out at both ends.

    Returns
    -------
    float
        The lag [samples], positive when ``e`` lags.
    """
    return lag_match(e, ref, max_lag, trim)[0]


def lag_match(e: np.ndarray, ref: np.ndarray, max_lag: int, trim: int = 0) -> tuple[float, float]:
    """Delay of ``e`` behind ``ref`` [samples] (positive: ``e`` lags), by cross-correlation.

    Least-squares delay: the lag ``l`` in +-``max_lag`` minimises
    ``sum_n (e[n] - ref[n - l])^2 = sum e^2 - 2 c[l] + sum_n ref[n - l]^2`` over all samples
    ``n``, with ``c`` the cross-correlation (FFT) and the reference extended beyond its ends by
    its first/last value. The sum over ``n`` stays the same for every lag, so the estimate's
    own noise adds a constant and does not bias the lag (as a shrinking overlap would). The
    minimum is refined to a fraction of a sample by a parabola through it and its neighbours.
    ``trim`` samples are left out at both ends first (edge effects of the reference).

    Parameters
    ----------
    e : numpy.ndarray, shape (N,)
        The estimate.
    ref : numpy.ndarray, shape (N,)
        The reference (same unit).
    max_lag : int
        Largest lag searched [samples].
    trim : int
        Samples left out at both ends.

    Returns
    -------
    (float, float)
        The lag [samples] and the correlation coefficient of ``e`` with the reference shifted
        by the (integer) best lag: near 1 when ``e`` is a delayed copy of the reference; a low
        value means the lag says little (e.g. an estimate dominated by noise or transients).
        NaN, NaN if a signal is not finite or the reference constant.
    """
    from scipy import fft

    if trim:
        e, ref = e[trim:-trim], ref[trim:-trim]
    n, m = e.size, max(1, int(max_lag))
    if n < 3 or not (np.all(np.isfinite(e)) and np.all(np.isfinite(ref))) or np.ptp(ref) == 0:
        return float("nan"), float("nan")
    r = np.pad(ref, m, mode="edge")  # r[j] = ref[j - m], held beyond the ends
    # c[k] = sum_n e[n] r[n + k] = sum e[n] ref[n - l], l = m - k, for k = 0..2m: a circular
    # correlation of length L >= n + 2m has no wrap-around for these k (half the length of
    # the full linear correlation that scipy.signal.correlate would transform)
    size = fft.next_fast_len(r.size, real=True)
    c = fft.irfft(fft.rfft(r, size) * np.conj(fft.rfft(e, size)), size)[: 2 * m + 1]
    cr = np.concatenate([[0.0], np.cumsum(r * r)])
    k = np.arange(2 * m + 1)
    rr = cr[k + n] - cr[k]
    cost = rr - 2.0 * c
    i = int(np.argmin(cost))
    lag = float(m - i)
    if 0 < i < cost.size - 1:
        den = cost[i - 1] - 2.0 * cost[i] + cost[i + 1]
        if den > 0:
            lag -= 0.5 * (cost[i - 1] - cost[i + 1]) / den
    shifted = r[i : i + n]
    rho = np.corrcoef(e, shifted)[0, 1] if np.ptp(e) > 0 and np.ptp(shifted) > 0 else np.nan
    return float(lag), float(rho)


def integration_residual_rms(x: np.ndarray, v: np.ndarray, dt: float) -> float:
    """How well a velocity estimate integrates back to the signal.

    Parameters
    ----------
    x : numpy.ndarray, shape (N,)
        The signal [U].
    v : numpy.ndarray, shape (N,)
        Its velocity estimate [U/s].
    dt : float
        Sampling period [s].

    Returns
    -------
    float
        RMS of ``x - (x[0] + integral of v dt)`` (trapezoidal) [U]; NaN if ``v`` is not
        finite.
    """
    from scipy.integrate import cumulative_trapezoid

    if not np.all(np.isfinite(v)):
        return float("nan")
    r = x - (x[0] + cumulative_trapezoid(v, dx=dt, initial=0.0))
    return float(np.sqrt(np.mean(r**2)))


def judge(
    z: np.ndarray, x: np.ndarray, dt: float, ref: np.ndarray, window: int, max_lag: int,
    *, lags: bool = True,
) -> dict:
    """Judge estimates ``z`` of signal ``x`` without ground truth.

    Parameters
    ----------
    z : numpy.ndarray, shape (N, order + 1)
        Estimates; column j is f^(j) [U/s^j].
    x : numpy.ndarray, shape (N,)
        The signal [U].
    dt : float
        Sampling period [s].
    ref : numpy.ndarray, shape (N, 4)
        :func:`savgol_reference` of ``x``.
    window : int
        Reference window [samples] (also the high-pass window and the trim at both ends).
    max_lag : int
        Largest lag searched [samples].
    lags : bool
        False: skip :func:`lag_match` (``v_lag``, ``v_match``, ``a_lag``, ``a_match`` are
        None), e.g. for the reference judged against itself (lag 0 by definition).

    Returns
    -------
    dict
        ``v_noise`` [U/s], ``a_noise`` [U/s^2]: :func:`highpass_rms` of velocity and
        acceleration; ``v_lag``, ``a_lag`` [samples] and ``v_match``, ``a_match`` (correlation
        coefficient at that lag): :func:`lag_match` against the reference;
        ``residual`` [U]: :func:`integration_residual_rms`. None where the estimate lacks
        that derivative, NaN where it is not finite.
    """
    out: dict = {}
    for j, name in ((1, "v"), (2, "a")):
        if z.shape[1] > j:
            out[f"{name}_noise"] = highpass_rms(z[:, j], window)
            lag, rho = (lag_match(z[:, j], ref[:, j], max_lag, trim=window // 2) if lags
                        else (None, None))
            out[f"{name}_lag"], out[f"{name}_match"] = lag, rho
        else:
            out[f"{name}_noise"] = out[f"{name}_lag"] = out[f"{name}_match"] = None
    out["residual"] = integration_residual_rms(x, z[:, 1], dt) if z.shape[1] > 1 else None
    return out


