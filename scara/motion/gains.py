"""Gain matrices: conversion, positive definiteness and discrete-time stability bounds.

A gain is a real number or an array of real numbers: a string, a boolean, None, a ragged list
or a non-finite entry is a :class:`~scara.errors.GainError` naming the gain.
"""

from __future__ import annotations

import math

import numpy as np

from scara.core.errors import GainError, InputError
from scara.core.validate import as_numbers, as_scalar


def gain_values(value: object, name: str) -> np.ndarray:
    """``value`` as a finite float array of any shape, or a GainError naming gain ``name``."""
    try:
        return as_numbers(value, None, f"gain {name}")
    except InputError as exc:
        raise GainError(str(exc)) from None


def gain_scalar(
    value: object, name: str, positive: bool = False, nonnegative: bool = False, unit: str = ""
) -> float:
    """``value`` as one finite float (``positive``: > 0, ``nonnegative``: >= 0), else GainError."""
    try:
        return as_scalar(value, name, positive=positive, nonnegative=nonnegative, unit=unit)
    except InputError as exc:
        raise GainError(f"gain {exc}") from None


def as_gain_matrix(
    value: float | np.ndarray, n: int, name: str, allow_zero: bool = False
) -> np.ndarray:
    """(n, n) symmetric gain from a scalar (times I), a diagonal (n,) or a matrix (n, n).

    Raises:
        GainError: wrong shape, non-finite, not symmetric, or not positive definite
            (positive semi-definite with ``allow_zero``).
    """
    a = gain_values(value, name)
    if a.ndim == 0:
        K = float(a) * np.eye(n)
    elif a.shape == (n,):
        K = np.diag(a)
    elif a.shape == (n, n):
        K = a.copy()
    else:
        raise GainError(f"gain {name} must be a scalar, ({n},) or ({n}, {n}); got shape {a.shape}")
    if not np.allclose(K, K.T, atol=1e-12):
        raise GainError(f"gain {name} must be symmetric, got {K.tolist()}")
    lo = float(np.linalg.eigvalsh(K).min())
    if lo < 0 or (lo == 0 and not allow_zero):
        rule = "positive semi-definite" if allow_zero else "positive definite"
        raise GainError(f"gain {name} must be {rule}; its smallest eigenvalue is {lo:g}")
    return K


def check_first_order_bound(K: np.ndarray, dt: float, name: str, note: str = "") -> None:
    """Euler error map e+ = (I - dt K) e is stable iff dt * lambda_max(K) < 2."""
    lam = float(np.linalg.eigvalsh(K).max())
    if lam * dt >= 2.0:
        extra = f" ({note})" if note else ""
        raise GainError(
            f"gain {name} = {lam:g} is beyond the discrete stability bound for dt: "
            f"||{name}|| dt = {lam * dt:g} must be < 2{extra}; largest stable {name} = {2.0 / dt:g}"
        )


def second_order_spectral_radius(kp: float, kd: float, dt: float) -> float:
    """Spectral radius of e'' = -kd e' - kp e with ddq held over dt and integrated exactly.

    inf when the gains are so large that the map overflows (unstable, not an error here).
    """
    A = np.array([[1 - kp * dt * dt / 2, dt - kd * dt * dt / 2], [-kp * dt, 1 - kd * dt]])
    if not np.isfinite(A).all():
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def check_second_order_bound(KP: np.ndarray, KD: np.ndarray, dt: float) -> None:
    """Each axis of the discretised e'' + KD e' + KP e = 0 must be stable (radius < 1)."""
    for kp, kd in zip(np.linalg.eigvalsh(KP), np.linalg.eigvalsh(KD)):
        rho = second_order_spectral_radius(float(kp), float(kd), dt)
        if not rho < 1.0:  # NaN-safe
            raise GainError(
                f"gains KP = {kp:g}, KD = {kd:g} are beyond the discrete stability bound for "
                f"dt = {dt:g} s (spectral radius {rho:.4g} >= 1; KD dt = {kd * dt:g} must stay "
                "well below 2)"
            )


def sampled_loop_matrix(
    kp: float,
    kd: float,
    dt: float,
    delay: int = 0,
    filter_a: float | None = None,
    adaptation: float = 0.0,
    lam: float = 0.0,
    inv_b: float = 0.0,
) -> np.ndarray:
    """One control step of an axis's error loop as a matrix: the plant, the sensors, the law.

    The plant is the double integrator ``e'' = u`` with u held over dt (integrated exactly);
    the sensors read the position and the velocity, the velocity through the first-order
    filter of the finite difference ``v_k = a v_k-1 + (1 - a) (e_k - e_k-1) / dt`` when
    ``filter_a`` is given (a = exp(-2 pi f_c dt), :class:`scara.sensors.SensorOptions`), and
    the law reads the measurement of ``delay`` steps ago, as :func:`scara.sensors.sense`
    hands it on. The law is ``u = -kp e_m - kd v_m - inv_b z`` with, when ``adaptation``
    (a = (Y K_pi^-1 Y^T)_ii [torque^2 s / rad^2 ...]) is not 0, the adaptive law's torque
    error z = Y pi~ advanced by explicit Euler, ``z+ = z + dt a (v_m + lam e_m)``
    (:func:`scara.control.adaptive.check_adaptation_gain`).

    The state is ``[e, e', (e_k-1, v_k-1) with the filter, (e_m, v_m) of the last delay
    steps, (z)]``; the loop is stable iff the matrix's spectral radius is < 1. With no delay,
    no filter and no adaptation it is :func:`second_order_spectral_radius`'s matrix.
    """
    d = int(delay)
    filt = filter_a is not None
    adapt = adaptation != 0.0
    n = 2 + (2 if filt else 0) + 2 * d + (1 if adapt else 0)
    i_line = 4 if filt else 2
    i_z = n - 1
    A = np.zeros((n, n))
    for col in range(n):
        x = np.zeros(n)
        x[col] = 1.0
        e, de = x[0], x[1]
        vm = de
        if filt:
            a = float(filter_a)  # type: ignore[arg-type]
            vm = a * x[3] + (1.0 - a) * (e - x[2]) / dt
        line = [(e, vm)] + [(x[i_line + 2 * j], x[i_line + 2 * j + 1]) for j in range(d)]
        pm_used, vm_used = line[d]
        z = x[i_z] if adapt else 0.0
        u = -kp * pm_used - kd * vm_used - inv_b * z
        y = np.zeros(n)
        y[0], y[1] = e + dt * de + 0.5 * dt * dt * u, de + dt * u
        if filt:
            y[2], y[3] = e, vm
        for j in range(d):
            y[i_line + 2 * j], y[i_line + 2 * j + 1] = line[j]
        if adapt:
            y[i_z] = z + dt * adaptation * (vm_used + lam * pm_used)
        A[:, col] = y
    return A


def sampled_loop_radius(
    kp: float,
    kd: float,
    dt: float,
    delay: int = 0,
    filter_a: float | None = None,
    adaptation: float = 0.0,
    lam: float = 0.0,
    inv_b: float = 0.0,
) -> float:
    """Spectral radius of :func:`sampled_loop_matrix` (inf when it overflows)."""
    with np.errstate(over="ignore", invalid="ignore"):
        A = sampled_loop_matrix(kp, kd, dt, delay, filter_a, adaptation, lam, inv_b)
    if not np.isfinite(A).all():
        return math.inf
    return float(np.max(np.abs(np.linalg.eigvals(A))))


def stability_edge(radius_of_scale, hi: float = 1.0, iterations: int = 60) -> float:
    """The largest scale s with ``radius_of_scale(s) < 1`` (the stable side of the edge), by
    bisection: from ``hi`` doubled while stable (up to 2^40 hi), or halved while unstable
    (0.0 when no s down to 2^-60 hi is stable)."""
    lo = 0.0
    if radius_of_scale(hi) < 1.0:
        for _ in range(40):
            lo, hi = hi, 2.0 * hi
            if not radius_of_scale(hi) < 1.0:
                break
        else:
            return hi
    else:
        for _ in range(60):
            if radius_of_scale(0.5 * hi) < 1.0:
                lo = 0.5 * hi
                break
            hi *= 0.5
        else:
            return 0.0
    for _ in range(iterations):
        mid = 0.5 * (lo + hi)
        lo, hi = (mid, hi) if radius_of_scale(mid) < 1.0 else (lo, mid)
    return lo
