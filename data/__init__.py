"""driverloop's shipped data: scenarios, driver profiles, protocols and parameter files.

Installed as the package ``driverloop_data``, so it is found from an installed
distribution as well as from a checkout.
"""

from importlib import resources
from importlib.resources.abc import Traversable


def resource(relative: str) -> Traversable:
    """A shipped data file, e.g. ``resource("scenarios/paper-1.toml")``."""
    return resources.files(__name__).joinpath(relative)
