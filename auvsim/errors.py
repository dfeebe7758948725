"""User-facing error types: anything a user can fix is a `UserError` (exit status 2, no traceback)."""

from __future__ import annotations


class UserError(Exception):
    """An error caused by user input (config, route file, CLI argument); printed as one line."""


class ConfigError(UserError):
    """A configuration value or key is invalid."""


class RouteError(UserError):
    """A route file or route definition is invalid."""
