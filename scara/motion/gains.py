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
