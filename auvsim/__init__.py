"""auvsim: AUV subsea cable search and inspection simulator (GraphSLAM map-guided search)."""

from auvsim.cable_frame import CableFrame
from auvsim.config import Config, load_config
from auvsim.errors import ConfigError, RouteError, UserError
from auvsim.metrics import observation_efficiency
from auvsim.routes import REFERENCE_ROUTES, PriorMap, Route, make_prior, reference_route, route_from_config

__all__ = [
    "REFERENCE_ROUTES",
    "CableFrame",
    "Config",
    "ConfigError",
    "PriorMap",
    "Route",
    "RouteError",
    "UserError",
    "load_config",
    "make_prior",
    "observation_efficiency",
    "reference_route",
    "route_from_config",
]
__version__ = "0.1.0"
