"""Cable mapping: GraphSLAM route estimate (GTSAM ISAM2) with catenary-bounded uncertainty."""

from auvsim.mapping.catenary import catenary_envelope, catenary_parameter_m, envelope_from_config
from auvsim.mapping.graph_slam import CableMapper, UpdateInfo
from auvsim.mapping.plot import plot_posterior

__all__ = [
    "CableMapper",
    "UpdateInfo",
    "catenary_envelope",
    "catenary_parameter_m",
    "envelope_from_config",
    "plot_posterior",
]
