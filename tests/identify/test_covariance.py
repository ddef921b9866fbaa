"""The interval covariance of the multiple shooting (ehservo.identify.shooting.Shooting.covariance)
on linear problems whose answer is known: the delete-one-window jackknife agrees with the
window-clustered sandwich when the information is spread over the windows, and is wider when
one window holds most of it (where the sandwich is too narrow)."""

import numpy as np
import pytest

from ehservo.identify.shooting import Shooting


def _problem(rng, nw=200, mw=30, nt=3, heavy=1.0):
    """A linear problem with unit white noise at true parameters 0: the Jacobian blocks, the
    least-squares residuals and the estimate (states and parameters fitted)."""
    sh = Shooting.__new__(Shooting)
    sh.nt, sh.nw, sh.mw = nt, nw, mw
    Jt = rng.normal(size=(nw, mw, nt))
    Js = rng.normal(size=(nw, mw, 4))
    Jt[0] *= heavy  # window 0's sensitivity to the parameters
    e = rng.normal(size=(nw, mw))
    # profile each window's states out, then solve for the parameters
    P = np.einsum("wmi,wij,wnj->wmn", Js, np.linalg.inv(np.einsum("wmi,wmj->wij", Js, Js)), Js)
    Q = np.eye(mw)[None] - P
    Jq = np.einsum("wmn,wni->wmi", Q, Jt)
    eq = np.einsum("wmn,wn->wm", Q, e)
    theta = np.linalg.solve(np.einsum("wmi,wmj->ij", Jq, Jq), np.einsum("wmi,wm->i", Jq, eq))
    r = (eq - np.einsum("wmi,i->wm", Jq, theta)).ravel()
    # residuals are measured minus model: the Jacobian of r is -J
    return sh, -Jt, -Js, r, theta


def test_jackknife_matches_the_sandwich_when_no_window_dominates():
    sh, Jt, Js, r, _ = _problem(np.random.default_rng(0))
    sd_j = np.sqrt(np.diag(sh.covariance(Jt, Js, r)))
    sd_s = np.sqrt(np.diag(sh.covariance(Jt, Js, r, method="sandwich")))
    np.testing.assert_allclose(sd_j, sd_s, rtol=0.05)


def test_jackknife_covers_when_one_window_holds_the_information():
    # window 0 is 30x as sensitive (about 80 % of the information): over 40 noise draws
    # (120 intervals) the sandwich's 95 % intervals held the truth 68 % of the time (mean
    # squared standardised error 4.2), the jackknife's 91 % (1.6); with no heavy window
    # both 97 % (0.91)
    rng = np.random.default_rng(1)
    zj, zs = [], []
    for _ in range(40):
        sh, Jt, Js, r, theta = _problem(rng, heavy=30.0)
        zj.append(theta / np.sqrt(np.diag(sh.covariance(Jt, Js, r))))
        zs.append(theta / np.sqrt(np.diag(sh.covariance(Jt, Js, r, method="sandwich"))))
    zj, zs = np.abs(zj), np.abs(zs)
    assert np.mean(zs <= 1.96) < 0.8 and np.mean(zs * zs) > 2.5
    assert np.mean(zj <= 1.96) > 0.85 and np.mean(zj * zj) < 2.0


def test_unknown_method_is_refused():
    sh, Jt, Js, r, _ = _problem(np.random.default_rng(2), nw=10)
    with pytest.raises(ValueError, match="method"):
        sh.covariance(Jt, Js, r, method="hessian")
