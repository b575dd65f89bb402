"""The universal fit without scipy.optimize when least_squares would not move (issue 11: start-up).

``fits._least_squares_stops_at_start`` decides, from the finite-difference Jacobian that
``scipy.optimize.least_squares`` itself estimates, whether its first convergence test passes;
then ``fit_universal`` takes the linear solution, which is what least_squares returns.  These
tests check that claim against least_squares on the kinds of problem the fit makes (a constant,
ln θ, ln(τ/p_a + 1); scattered, exact, nearly collinear, exactly determined), bit for bit.
"""

from __future__ import annotations

import math
import subprocess
import sys

import numpy as np
import pandas as pd
import pytest

from virtual_lab.reduction import fits

least_squares = pytest.importorskip("scipy.optimize").least_squares
scipy = pytest.importorskip("scipy")
CHECKED = ".".join(scipy.__version__.split(".")[:2]) in fits.LSQ_CHECKED_SCIPY
PA = fits.PA


def problems(seed: int, count: int):
    rng = np.random.default_rng(seed)
    for trial in range(count):
        n = int(rng.integers(2, 80))
        k = int(rng.integers(1, 4))
        th = rng.uniform(50e3, 800e3, n)
        tau = rng.uniform(5e3, 300e3, n)
        cols = [np.log(th / PA), np.log(tau / PA + 1.0)]
        if trial % 4 == 0:  # nearly collinear regressors
            cols[1] = 0.5 * cols[0] + rng.normal(0.0, 10.0 ** -rng.uniform(1, 5), n)
        X = np.column_stack([np.ones(n)] + cols[: k - 1])
        if n < X.shape[1]:
            continue
        if trial % 3 == 0:  # the model's own moduli (an exact fit, up to rounding)
            y = X @ rng.normal(0.0, 1.0, X.shape[1])
        else:
            y = np.log(rng.uniform(50e6, 300e6, n) / PA)
        p0, *_ = np.linalg.lstsq(X, y, rcond=None)
        yield X, y, p0, n > X.shape[1]


@pytest.mark.skipif(not CHECKED, reason="the shortcut is off for this scipy release")
def test_least_squares_returns_the_linear_solution_whenever_the_shortcut_says_so():
    taken = 0
    for X, y, p0, lm in problems(11, 600):
        res = least_squares(lambda p: X @ p - y, p0, method="lm" if lm else "trf")
        if fits._least_squares_stops_at_start(X, y, p0, lm):
            taken += 1
            assert np.array_equal(res.x, p0), (X.shape, lm)
    assert taken > 200  # the shortcut is taken (and so tested) on most of them


@pytest.mark.skipif(not CHECKED, reason="the shortcut is off for this scipy release")
def test_the_jacobian_is_the_one_least_squares_estimates():
    # least_squares reports its Jacobian at the solution; where that is p0, it is the one the
    # shortcut's gradient test uses (same formula: the decision rests on it)
    seen = 0
    for X, y, p0, lm in problems(12, 150):
        res = least_squares(lambda p: X @ p - y, p0, method="lm" if lm else "trf")
        if not np.array_equal(res.x, p0):
            continue
        f = X @ p0 - y
        sign = (p0 >= 0).astype(float) * 2 - 1
        h = np.finfo(float).eps ** 0.5 * sign * np.maximum(1.0, np.abs(p0))
        J = np.empty(X.shape)
        for j in range(p0.size):
            x1 = p0.copy()
            x1[j] = p0[j] + h[j]
            J[:, j] = (X @ x1 - y - f) / (x1[j] - p0[j])
        assert np.array_equal(np.asarray(res.jac), J)
        seen += 1
    assert seen > 50


def test_the_shortcut_declines_a_gradient_above_the_tolerance_and_non_finite_data():
    X = np.column_stack([np.ones(5), np.arange(5.0)])
    y = np.array([0.0, 1.0, 1.5, 3.5, 4.0])
    p0, *_ = np.linalg.lstsq(X, y, rcond=None)
    assert fits._least_squares_stops_at_start(X, y, p0, True) == CHECKED
    assert not fits._least_squares_stops_at_start(X, y, p0 + 1e-3, True)  # not at the optimum
    assert not fits._least_squares_stops_at_start(X, y, p0 + 1e-3, False)
    bad = y.copy()
    bad[2] = np.nan
    assert not fits._least_squares_stops_at_start(X, bad, p0, True)


def _cycles(s3, q, Mr):
    s1 = s3 + q
    return pd.DataFrame({"reduced": True, "resilient modulus [Pa]": Mr, "bulk stress [Pa]": s1 + 2 * s3,
                         "octahedral shear stress [Pa]": math.sqrt(2) / 3 * q})


def test_fit_universal_is_the_same_with_and_without_the_shortcut(monkeypatch):
    rng = np.random.default_rng(5)
    s3 = np.repeat(np.array([20.7, 34.5, 68.9, 103.4, 137.9]) * 1e3, 3)
    q = np.tile([0.1, 0.2, 0.3], 5) * 3 * s3
    th, tau = 3 * s3 + q, math.sqrt(2) / 3 * q
    exact = 900.0 * PA * (th / PA) ** 0.6 * (tau / PA + 1) ** -0.2
    scattered = exact * np.exp(rng.normal(0.0, 0.05, exact.size))
    every, three = np.arange(15), np.array([0, 4, 8])  # least squares ("lm"); exactly determined ("trf")
    cases = [(exact, every), (scattered, every), (scattered, three)]
    fast = [fits.fit_universal(_cycles(s3[i], q[i], Mr[i])) for Mr, i in cases]
    monkeypatch.setattr(fits, "_least_squares_stops_at_start", lambda *a: False)
    slow = [fits.fit_universal(_cycles(s3[i], q[i], Mr[i])) for Mr, i in cases]
    assert all(f.k3 is not None for f in fast), fast
    assert fast == slow  # dataclass equality: every float bit for bit


def test_a_universal_fit_from_the_linear_solution_imports_no_scipy_optimize(tmp_path):
    # 75 cycles like AASHTO T 307's: five σ3, three deviators, five cycles each, 3 % scatter
    code = ("import sys, math, numpy as np, pandas as pd\nfrom virtual_lab.reduction.fits import fit_universal, PA\n"
            "s3 = np.repeat(np.array([20.7, 34.5, 68.9, 103.4, 137.9]) * 1e3, 15)\n"
            "q = np.tile([0.1, 0.2, 0.3], 25) * 3 * s3\nth, tau = 3 * s3 + q, math.sqrt(2) / 3 * q\n"
            "Mr = 900.0 * PA * (th / PA) ** 0.6 * (tau / PA + 1) ** -0.2 * np.exp(0.03 * np.sin(np.arange(75.0)))\n"
            "fit = fit_universal(pd.DataFrame({'reduced': True, 'resilient modulus [Pa]': Mr, "
            "'bulk stress [Pa]': th, 'octahedral shear stress [Pa]': tau}))\n"
            "assert fit.k1 is not None and fit.k2 is not None and fit.k3 is not None, fit\n"
            "print('scipy.optimize' in sys.modules)\n")
    done = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, cwd=tmp_path, check=True)
    assert done.stdout.split()[-1] == ("False" if CHECKED else "True")
