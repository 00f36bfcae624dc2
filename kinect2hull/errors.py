"""Exception types that the CLI turns into one-line messages and exit codes."""

from __future__ import annotations


class Kinect2HullError(Exception):
    """Base class for errors meant to be shown to a person (no traceback)."""

    exit_code = 1


class DataError(Kinect2HullError, ValueError):
    """The input data is unusable (missing, truncated, wrong dtype, nothing left).

    Exit code 1.
    """

    exit_code = 1


class NoObjectsError(DataError):
    """The scene holds no object (a blank wall, an empty table): the filter found
    nothing above the support plane. Stages turn it into an empty hull set (with a
    warning) unless objects are required. Exit code 1 when raised."""


class ConfigError(Kinect2HullError, ValueError):
    """A usage or configuration problem (bad option, bad recipe, bad camera JSON field).

    Exit code 2.
    """

    exit_code = 2


class CollisionFound(Kinect2HullError):
    """Raised by `check` to report that something collides. Exit code 4."""

    exit_code = 4
