"""Fringe fits for :mod:`.interference`: a Gaussian envelope times A + B cos(q(x − x_ref) − θ)
fitted by least squares to a sampled density, and the shift between two runs (the method and
its conventions are in :mod:`.interference`'s docstring; this module holds the fitting so that
the curves and samplers stay one readable module).
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np

from curvedspin.classical.errors import InputError

__all__ = ["InterferenceError", "FringeFit", "fit_fringes", "FringeShift", "fringe_shift"]


class InterferenceError(InputError):
    """Bad input for an interference observable (one-line message)."""


@dataclass(frozen=True)
class FringeFit:
    """A fit of G(x)[A + B cos(q(x − x_ref) − θ)] (module docstring) and its 1σ errors.

    ``visibility_raw`` is (I_max − I_min)/(I_max + I_min) of the data within half a fringe
    of x₀ (the envelope not divided out)."""

    spacing: float
    spacing_error: float
    wavenumber: float
    phase: float
    phase_error: float
    visibility: float
    visibility_error: float
    visibility_raw: float
    centre: float
    envelope_width: float
    amplitude: float
    x_ref: float
    window: float
    residual_rms: float
    points: int

    def to_dict(self) -> dict:
        """JSON record (floats)."""
        return {k: (int(v) if k == "points" else float(v)) for k, v in self.__dict__.items()}


def _check_samples(x: np.ndarray, y: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    x, y = np.asarray(x, float).ravel(), np.asarray(y, float).ravel()
    if len(x) != len(y) or len(x) < 16:
        raise InterferenceError(f"a fringe fit needs at least 16 samples (x, I) of equal "
                                f"length, got {len(x)} and {len(y)}")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise InterferenceError("the sampled density has non-finite values")
    if np.any(np.diff(x) <= 0):
        raise InterferenceError("the sample positions must increase along the curve")
    if not np.max(y) > 0:
        raise InterferenceError("the density along the curve is zero: nothing to fit")
    return x, y


def _start(x: np.ndarray, y: np.ndarray) -> tuple[float, float, float]:
    """(x₀, σ, q) first guesses: moments, and the FFT peak of I − A·G."""
    w = np.maximum(y, 0.0)
    x0 = float(np.sum(x * w) / np.sum(w))
    sig = float(math.sqrt(max(np.sum((x - x0) ** 2 * w) / np.sum(w), 1e-300)))
    G = np.exp(-(x - x0) ** 2 / (2 * sig**2))
    r = y - (y @ G) / (G @ G) * G
    xu = np.linspace(x[0], x[-1], len(x))
    ru = np.interp(xu, x, r)
    dx = xu[1] - xu[0]
    nfft = 8 * len(xu)
    F = np.abs(np.fft.rfft(ru * np.hanning(len(xu)), nfft))
    k = 2 * math.pi * np.fft.rfftfreq(nfft, dx)
    F[k < 0.5 / sig] = 0.0                      # the envelope's own band
    i = int(np.argmax(F))
    if 0 < i < len(F) - 1 and min(F[i - 1], F[i + 1]) > 0:
        a, b, c = np.log(F[i - 1 : i + 2])
        i = i + 0.5 * (a - c) / (a - 2 * b + c)
    q = float(i * (k[1] - k[0]))
    if not q > 0:
        raise InterferenceError("no fringes found in the density along the curve")
    return x0, sig, q


def _model(p: np.ndarray, x: np.ndarray, x_ref: float) -> np.ndarray:
    x0, sig, q, a, b, c = p
    ph = q * (x - x_ref)
    return np.exp(-(x - x0) ** 2 / (2 * sig**2)) * (a + b * np.cos(ph) + c * np.sin(ph))


def fit_fringes(x: np.ndarray, density: np.ndarray, *, x_ref: float | None = None,
                window: float = 3.0) -> FringeFit:
    """Fit fringes under a Gaussian envelope to a sampled density (module docstring).

    Parameters
    ----------
    x : numpy.ndarray
        Positions along the curve (increasing; the curve's arc length).
    density : numpy.ndarray
        I at those positions.
    x_ref : float, optional
        Where the phase θ is measured (default: the envelope's centre from the moments).
    window : float
        Only samples within ``window`` envelope widths σ of the centre are fitted (≥ 1).

    Returns
    -------
    FringeFit

    Raises
    ------
    InterferenceError
        Too few or non-finite samples, no fringes, or a fit that does not converge.
    """
    from scipy.optimize import least_squares

    x, y = _check_samples(x, density)
    if not (math.isfinite(window) and window >= 1):
        raise InterferenceError(f"the fit window must be at least 1 envelope width, got "
                                f"{window!r}")
    x0, sig, q = _start(x, y)
    xr = x0 if x_ref is None else float(x_ref)
    sel = np.abs(x - x0) <= window * sig
    if np.sum(sel) < 16:
        raise InterferenceError(f"only {int(np.sum(sel))} samples within {window:g} envelope "
                                "widths: sample the curve more finely")
    xs, ys = x[sel], y[sel]
    G = np.exp(-(xs - x0) ** 2 / (2 * sig**2))
    ph = q * (xs - xr)
    lin = np.linalg.lstsq(np.column_stack([G, G * np.cos(ph), G * np.sin(ph)]), ys,
                          rcond=None)[0]
    p0 = np.array([x0, sig, q, *lin])
    scale = float(np.max(np.abs(ys)))
    res = least_squares(lambda p: (_model(p, xs, xr) - ys) / scale, p0, method="lm",
                        xtol=1e-12, ftol=1e-12, gtol=1e-12)
    p = res.x
    if not res.success or not np.all(np.isfinite(p)) or not p[3] > 0:
        raise InterferenceError("the fringe fit did not converge")
    dof = max(len(xs) - len(p), 1)
    s2 = float(np.sum(res.fun**2)) / dof
    try:
        # residuals and Jacobian are both in units of ``scale``: their ratio is not
        cov = np.linalg.inv(res.jac.T @ res.jac) * s2
    except np.linalg.LinAlgError:
        cov = np.full((6, 6), np.inf)
    x0, sig, q, a, b, c = p
    sig = abs(sig)
    B = math.hypot(b, c)
    theta = math.atan2(c, b)
    gq = np.array([0, 0, -2 * math.pi / q**2, 0, 0, 0])
    gth = np.array([0, 0, 0, 0, -c, b]) / max(B**2, 1e-300)
    gv = np.array([0, 0, 0, -B / a**2, b / (a * B), c / (a * B)]) if B > 0 else np.zeros(6)
    err = [float(math.sqrt(max(g @ cov @ g, 0.0))) for g in (gq, gth, gv)]
    lam = 2 * math.pi / q
    near = np.abs(x - x0) <= 0.5 * lam
    raw = float((np.max(y[near]) - np.min(y[near])) / (np.max(y[near]) + np.min(y[near]))) \
        if np.sum(near) >= 3 else float("nan")
    return FringeFit(spacing=lam, spacing_error=err[0], wavenumber=float(q), phase=theta,
                     phase_error=err[1], visibility=B / a, visibility_error=err[2],
                     visibility_raw=raw, centre=float(x0), envelope_width=float(sig),
                     amplitude=float(a), x_ref=xr, window=float(window),
                     residual_rms=float(math.sqrt(s2)) * scale, points=int(len(xs)))


@dataclass(frozen=True)
class FringeShift:
    """The shift of run b's fringes relative to run a's, in fringes (wrapped to (−½, ½];
    positive toward increasing x), with ``error`` = √(error_fit² + error_window²)."""

    shift: float
    error: float
    error_fit: float
    error_window: float
    fit_a: FringeFit
    fit_b: FringeFit

    def to_dict(self) -> dict:
        """JSON record: the shift, its errors and both fits."""
        return {"shift": self.shift, "error": self.error, "error_fit": self.error_fit,
                "error_window": self.error_window, "fit_a": self.fit_a.to_dict(),
                "fit_b": self.fit_b.to_dict()}


def _wrap(f: float) -> float:
    """f wrapped to (−½, ½]."""
    return float(0.5 - ((0.5 - f) % 1.0))


def fringe_shift(x: np.ndarray, density_a: np.ndarray, density_b: np.ndarray, *,
                 x_ref: float | None = None, windows: tuple[float, float] = (3.0, 2.0)
                 ) -> FringeShift:
    """The fringe shift between two runs sampled at the same positions (module docstring).

    Parameters
    ----------
    x : numpy.ndarray
        Positions along the curve.
    density_a, density_b : numpy.ndarray
        The two runs' densities there.
    x_ref : float, optional
        Where both phases are measured (default: run a's envelope centre).
    windows : tuple of float
        The two fit windows, in envelope widths; the first gives the reported fits.

    Returns
    -------
    FringeShift
    """
    if x_ref is None:
        x_ref = _start(*_check_samples(x, density_a))[0]
    shifts, fits = [], []
    for w in windows:
        fa = fit_fringes(x, density_a, x_ref=x_ref, window=w)
        fb = fit_fringes(x, density_b, x_ref=x_ref, window=w)
        shifts.append(_wrap((fb.phase - fa.phase) / (2 * math.pi)))
        fits.append((fa, fb))
    fa, fb = fits[0]
    e_fit = math.hypot(fa.phase_error, fb.phase_error) / (2 * math.pi)
    e_win = max(abs(_wrap(s - shifts[0])) for s in shifts)
    return FringeShift(shift=shifts[0], error=math.hypot(e_fit, e_win), error_fit=e_fit,
                       error_window=e_win, fit_a=fa, fit_b=fb)
