"""The vehicle's constant heading bias and DVL scale factor as a linear map on the dead-reckoned displacement.

Dead reckoning integrates the DVL velocity (scaled by ``1 + s``) rotated by the AHRS heading (offset by ``b``),
so with both constant (as `auvsim.vehicle.navigation.NavSensors` draws them, once per mission) the
estimated track is the true one rotated by ``b`` and scaled by ``1 + s`` about the start. To first order in
``(b, s)`` the navigation error ``e = x_hat - x`` then changes between two estimates by

    ``de = b * J dx_hat + s * dx_hat``,   ``J`` = rotation by +90 deg,

which is linear in the bias vector ``beta = (b [rad], s [-])`` and path-independent: revisiting a place
returns the same error, so only absolute references at different places (the prior map's shape) make
``beta`` observable; the second-order remainder is ``(b**2 + s**2) |dx| / 2`` (0.1 m over 10 km at 0.5 %).
The cable frame is a proper rotation of ENU (`auvsim.cable_frame`), so ``J`` is the same in both.
"""

from __future__ import annotations

import numpy as np

MODES = ("off", "heading", "heading_dvl")


def bias_jacobian(dx_m: np.ndarray, mode: str) -> np.ndarray:
    """(2, 2) d(de)/d(beta) for a dead-reckoned displacement `dx_m` (2,): columns heading bias, DVL scale.

    In ``heading`` mode the scale column is zero: the scale then stays at its prior.
    """
    dx = np.asarray(dx_m, float).reshape(2)
    jac = np.zeros((2, 2))
    if mode == "off":
        return jac
    jac[:, 0] = (-dx[1], dx[0])
    if mode == "heading_dvl":
        jac[:, 1] = dx
    return jac


def bias_prior_sigmas(drift_frac: float, heading_share: float) -> np.ndarray:
    """Prior 1-sigma of (heading bias [rad], DVL scale [-]) from the drift per distance and its heading share.

    The same split as `auvsim.vehicle.navigation.DriftModel.from_drift`: ``b**2 + s**2 = frac**2``.
    """
    f = max(float(drift_frac), 1e-6)
    share = min(max(float(heading_share), 0.0), 1.0)
    return np.maximum(np.array([f * np.sqrt(share), f * np.sqrt(1.0 - share)]), 1e-9)


def white_sigma_m(drift_frac: float, distance_m: float) -> float:
    """1-sigma of the white (random-walk) part of the error over `distance_m` of travel: ``frac * sqrt(d * 1 m)``.

    It matches the existing pose chain's ``frac * d`` at its default 1 m pose spacing and grows like a random
    walk over gaps between sightings (the DVL/AHRS white noise of models/auv.json integrates to about
    0.002 per sqrt(m) at 0.25 m/s, so at the default 0.005 this errs wide by about 2.5x).
    """
    return float(drift_frac) * float(np.sqrt(max(distance_m, 0.0)))


def extrapolate_error(err_m: np.ndarray, dx_m: np.ndarray, beta: np.ndarray, mode: str) -> np.ndarray:
    """The navigation error after a further dead-reckoned displacement `dx_m`, with the bias estimate `beta`."""
    return np.asarray(err_m, float) + bias_jacobian(dx_m, mode) @ np.asarray(beta, float)
