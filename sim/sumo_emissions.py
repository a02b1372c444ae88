"""SUMO's own emission code, called as its shipped ``emissionsDrivingCycle`` binary.

SUMO (EPL-2.0 or GPL-2.0-or-later) is an optional extra, ``driverloop[sumo]``: its
coefficient tables stay inside the ``eclipse-sumo`` wheel and this module only runs the
binary, once per speed trace. The binary reads a ``;``-separated timeline of time, speed
(m/s) and acceleration (m/s^2) and writes one row per input row whose ``fuel`` column is
a *rate* in mg/s (SUMO >= 1.14). Its own totals (``--sum-output``) count every row as
one second, so for the sub-second steps of driverloop the rates are integrated here
with the trace's own step (docs/design.md §3.10).
"""

import math
import os
import subprocess
import tempfile
from functools import cache
from pathlib import Path

import numpy as np

FUEL_COLUMN = 9
"""Index of the fuel rate (mg/s) in a row of the binary's output: t, v, a, slope, CO, CO2, HC, PMx, NOx, fuel."""
TIMEOUT_S = 120.0
"""Longest one call may take (a 7200 s trace at 0.01 s takes about 2 s)."""


class SumoUnavailable(RuntimeError):
    """SUMO's wheel is not installed (``pip install 'driverloop[sumo]'``)."""


class UnknownEmissionClass(ValueError):
    """SUMO does not know the emission class asked for."""


@cache
def sumo_home() -> Path:
    """The folder of the installed ``eclipse-sumo`` wheel.

    Raises
    ------
    SumoUnavailable
        When the wheel is not installed.
    """
    try:
        import sumo
    except ImportError:
        raise SumoUnavailable("SUMO is not installed: pip install 'driverloop[sumo]'") from None
    home = Path(sumo.SUMO_HOME)
    if not (home / "bin" / "emissionsDrivingCycle").is_file():
        raise SumoUnavailable(f"SUMO at {home} has no bin/emissionsDrivingCycle: reinstall 'driverloop[sumo]'")
    return home


def sumo_available() -> bool:
    """Whether SUMO's emission binary can be called."""
    try:
        sumo_home()
    except SumoUnavailable:
        return False
    return True


@cache
def sumo_version() -> str:
    """The version of the installed SUMO wheel, recorded beside every score."""
    sumo_home()
    from importlib import metadata
    try:
        return metadata.version("eclipse-sumo")
    except metadata.PackageNotFoundError:
        return "unknown"


def fuel_rates_mgps(speeds_mps: np.ndarray, accels_mps2: np.ndarray, emission_class: str, step_s: float,
                    grade_rad: float = 0.0) -> np.ndarray:
    """SUMO's fuel rate at each sample of a speed trace, in mg/s.

    Parameters
    ----------
    speeds_mps, accels_mps2 : array_like
        Speed and acceleration (dv/dt, not the pedal command) at each sample.
    emission_class : str
        A SUMO emission class, e.g. ``HBEFA4/PC_petrol_Euro-4``.
    step_s : float
        Time between samples; written as the time column.
    grade_rad : float
        Road grade, passed as SUMO's global slope in degrees.

    Returns
    -------
    numpy.ndarray
        One rate per sample.

    Raises
    ------
    SumoUnavailable
        Without the wheel.
    RuntimeError
        When the binary fails (its first message is kept).
    """
    speeds = np.asarray(speeds_mps, dtype=float)
    accels = np.asarray(accels_mps2, dtype=float)
    sumo_home()
    if speeds.size == 0:
        return np.zeros(0)
    with tempfile.TemporaryDirectory(prefix="driverloop-sumo-") as folder:
        timeline, output = Path(folder) / "timeline.csv", Path(folder) / "rates.csv"
        times = np.arange(speeds.size) * step_s
        np.savetxt(timeline, np.column_stack([times, speeds, accels]), delimiter=";", fmt="%.9g")
        run_sumo_binary("emissionsDrivingCycle", ["--timeline-file", str(timeline), "--emission-class", emission_class,
                                                  "--output", str(output), "--slope", repr(math.degrees(grade_rad)),
                                                  "--no-warnings"], f" on {emission_class}")
        rates = np.loadtxt(output, delimiter=";", ndmin=2)
    if rates.shape[0] != speeds.size:
        raise RuntimeError(f"SUMO's emissionsDrivingCycle returned {rates.shape[0]} rows for {speeds.size} samples")
    return rates[:, FUEL_COLUMN]


def run_sumo_binary(name: str, arguments: list[str], about: str = "", timeout_s: float = TIMEOUT_S) -> None:
    """Run one of the wheel's binaries (``bin/<name>``) with ``SUMO_HOME`` set.

    Raises
    ------
    SumoUnavailable
        Without the wheel.
    RuntimeError
        When it fails: ``SUMO's <name> failed<about>:`` and its first line of complaint.
    """
    home = sumo_home()
    done = subprocess.run([str(home / "bin" / name), *arguments], capture_output=True, text=True,
                          env=dict(os.environ, SUMO_HOME=str(home)), timeout=timeout_s, check=False)
    if done.returncode != 0:
        message = (done.stderr.strip() or done.stdout.strip() or f"exit {done.returncode}").splitlines()[0]
        raise RuntimeError(f"SUMO's {name} failed{about}: {message}")


@cache
def check_emission_class(emission_class: str) -> None:
    """Raise :class:`UnknownEmissionClass` unless SUMO scores ``emission_class`` (one call, remembered).

    The call scores one sample that driverloop writes itself, so a failure means the class.
    """
    try:
        fuel_rates_mgps(np.array([10.0]), np.array([0.0]), emission_class, 1.0)
    except RuntimeError as exc:
        if isinstance(exc, SumoUnavailable):
            raise
        raise UnknownEmissionClass(f"SUMO does not know the emission class {emission_class!r}") from None
