"""The world of driverloop: road, traffic lights and SPaT, vehicle dynamics (Eq. 1),
fuel (Eq. 2), V2V messages, the episode loop and its metrics.

``sim`` knows nothing about how advice is made: controllers and drivers plug in
through the protocols in :mod:`sim.protocols`.
"""

from importlib import metadata as _metadata


def software_version() -> str:
    """The installed driverloop version, recorded in every result file."""
    try:
        return _metadata.version("driverloop")
    except _metadata.PackageNotFoundError:  # running from a checkout that was never installed
        return "0+unknown"
