"""Catenary envelope: how far a laid cable can wander laterally with along distance from an observed point.

Derivation (paper II-B: "the uncertainty grows from observed cable locations at a rate constrained
by catenary calculations ... based on assumed friction and cable load"):

A cable lying on the seabed with residual lay (bottom) tension ``T`` [N] can only hold a lateral
curve if seabed friction supplies the lateral load: equilibrium of a tensioned cable gives
``T * kappa = q`` with the lateral load per metre bounded by friction, ``|q| <= mu * w``
(``w`` submerged weight per metre [N/m], ``mu`` lateral friction coefficient). A tighter curve
slides sideways until it straightens; this is the standard curve-stability rule of cable and
pipe lay (minimum lay radius ``R_min = T / (mu * w)``, e.g. DNV-RP-F109 lateral soil resistance,
DNV-ST-F101 "lay on curves"). The largest lateral excursion a cable loaded at that limit can make
from a point it is known to pass through is the catenary of parameter ``a = T / (mu * w)`` [m]:

    y_cat(d) = a * (cosh(d / a) - 1)          (~ d**2 / (2 a) for d << a)

A single observation of a featureless cable fixes the point but not exactly its heading, so the
cable may leave it at up to ``psi`` (3-sigma) from the map direction, which adds a linear term.
The 3-sigma lateral envelope against along distance ``d`` from the nearest observation is

    E(d) = min(E_sat, d * tan(psi) + a * (cosh(d / a) - 1))

saturating at the prior's 3-sigma half-width ``E_sat`` (a cable can never be further from an
observation than the prior allows). The mapper uses ``E(d) / 3`` as the 1-sigma growth.

Defaults (MapperConfig): ``w = 8 N/m`` (light-weight deep-sea telecom cable, ~17-21 mm, about
0.8-1.0 kg/m in air, 0.5-0.8 kgf/m submerged: e.g. ASN OALC-4 LW, SubCom SL17 data sheets);
``mu = 0.6`` (lateral cable/pipe-soil friction 0.3-1.0 on sand and clay, DNV-RP-F109 / DNV-RP-F114);
``T = 2000 N`` (residual bottom tension of a few kN in controlled-slack lay); together
``a = 417 m``; ``psi = 15 deg`` (3-sigma heading disagreement between cable and map at an observed
point; a survey-grade route map rarely disagrees more). The mapper widens ``psi`` to the
disagreement it observes (``MapperConfig.heading_from_data``): a prior displaced by tens of
metres is also shifted along the cable, and on a meandering route its direction is then off by
far more than 15 deg. With no tension (``T = 0``) a cable can
take any curve and the envelope saturates at once.
"""

from __future__ import annotations

import numpy as np

from auvsim.config import MapperConfig


def catenary_parameter_m(submerged_weight_npm: float, friction_coeff: float, lay_tension_n: float) -> float:
    """``a = T / (mu * w)``: the tightest radius [m] a tensioned cable can hold on the seabed."""
    return float(lay_tension_n) / max(float(friction_coeff) * float(submerged_weight_npm), 1e-12)


def catenary_envelope(
    distance_m: np.ndarray | float,
    submerged_weight_npm: float = 8.0,
    friction_coeff: float = 0.6,
    lay_tension_n: float = 2000.0,
    heading_error_deg: float = 15.0,
    saturation_m: float = np.inf,
) -> np.ndarray:
    """3-sigma lateral deviation [m] at along distance `distance_m` from an observed cable point.

    Args:
        distance_m: along distance(s) from the nearest observation [m] (sign ignored).
        submerged_weight_npm: cable submerged weight per metre [N/m].
        friction_coeff: seabed lateral friction coefficient [-].
        lay_tension_n: residual lay tension [N].
        heading_error_deg: 3-sigma heading difference between cable and map at the observation [deg].
        saturation_m: prior 3-sigma half-width the envelope never exceeds [m].

    Returns:
        E(d) [m], same shape as `distance_m`; E(0) = 0, non-decreasing, <= saturation_m.
    """
    d = np.abs(np.asarray(distance_m, float))
    a = catenary_parameter_m(submerged_weight_npm, friction_coeff, lay_tension_n)
    if a <= 1e-9:
        return np.where(d > 0, saturation_m, 0.0)
    # cosh overflows past ~710; beyond that the envelope has long saturated anyway.
    sag = a * (np.cosh(np.minimum(d / a, 700.0)) - 1.0)
    return np.minimum(saturation_m, d * np.tan(np.radians(heading_error_deg)) + sag)


def envelope_from_config(distance_m: np.ndarray | float, cfg: MapperConfig, saturation_m: float = np.inf) -> np.ndarray:
    """`catenary_envelope` with the cable parameters of a `MapperConfig`."""
    return catenary_envelope(
        distance_m,
        cfg.submerged_weight_npm,
        cfg.friction_coeff,
        cfg.lay_tension_n,
        cfg.heading_error_deg,
        saturation_m,
    )
