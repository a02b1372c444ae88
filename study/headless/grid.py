"""A grid of headless episodes: scenarios x controllers x driver profiles x parameters x seeds.

The grid is TOML::

    scenarios = ["paper-1"]                      # shipped names or files
    controllers = ["passive", "smpc"]
    drivers = ["paper-scenario-1", "persistent"] # driver profiles; "" is the scenario's own driver
    seeds = {start = 0, count = 10}              # or a list [0, 1, 2]
    duration_s = 400.0                           # optional
    settings = ["controller.mpc.tree.k=20"]      # optional, applied to every episode

    [[variants]]                                 # optional parameter overrides; each is one variant
    name = "sigma-0.05"
    settings = ["controller.mpc.smoothing.zeta_width_mps2=0.05"]

Every cell is one episode, run on the local process pool or, with ``--scheduler``, on
a Dask distributed cluster. Each episode's files are written (by this process, never by
a worker) as it finishes, and a rerun skips finished ones recorded with the same
configuration, so an interrupted sweep resumes.

Variant names and driver names (a profile's name, or a profile file's stem) become
file names, so they follow :data:`study.names.NAME_PATTERN`; a driver is passed to the
scenario as a quoted TOML string, whatever characters its path holds.
"""


import json
from dataclasses import dataclass, fields
from pathlib import Path

import pandas as pd

from sim.validation import require
from study.configfile import build, read_toml
from study.errors import InputError
from study.headless.tasks import EpisodeTask
from study.names import MAX_SEED, NAME_FORM, NAME_PATTERN, checked_name
from study.scenario import CONTROLLER_NAMES, apply_setting, load_scenario, scenario_labels, scenario_path, with_overrides

MAX_SEEDS = 10_000
"""The most seeds a grid may list or count."""
MAX_EPISODES = 100_000
"""The most episodes (cells) a grid may hold."""

SETTING_FORM = "KEY=VALUE with a TOML value (strings quoted), e.g. controller.mpc.tree.k=20"
"""What each entry of a grid's ``settings`` (and a variant's) must look like."""


@dataclass(frozen=True)
class SeedRange:
    start: int = 0
    count: int = 1

    def __post_init__(self):
        require(1 <= self.count <= MAX_SEEDS, "count", f"an integer from 1 to {MAX_SEEDS}", self.count)
        require(0 <= self.start <= MAX_SEED - self.count + 1, "start",
                f"an integer from 0 to {MAX_SEED - self.count + 1}", self.start)


@dataclass(frozen=True)
class Variant:
    """A named set of ``key=value`` scenario overrides."""

    name: str = "base"
    settings: tuple[str, ...] = ()

    def __post_init__(self):
        require(bool(NAME_PATTERN.fullmatch(self.name)), "name", NAME_FORM, self.name)
        _require_settings(self.settings)


def _require_settings(settings: tuple[str, ...]) -> None:
    """Each of ``settings`` has the form ``KEY=VALUE`` with a TOML value (``InvalidField`` naming ``settings[i]``)."""
    for i, setting in enumerate(settings):
        try:
            apply_setting({}, setting)  # checks the form and the value's syntax; a fresh table has no conflicts
            well_formed = True
        except InputError:
            well_formed = False
        require(well_formed, f"settings[{i}]", SETTING_FORM, setting)


@dataclass(frozen=True)
class Grid:
    """A sweep's grid (see the module docstring for the file)."""

    scenarios: tuple[str, ...] = ("paper-1",)
    controllers: tuple[str, ...] = ("passive", "smpc")
    drivers: tuple[str, ...] = ("",)
    seeds: SeedRange = SeedRange()
    seed_list: tuple[int, ...] = ()
    duration_s: float = 0.0
    settings: tuple[str, ...] = ()
    variants: tuple[Variant, ...] = (Variant(),)

    def __post_init__(self):
        known = CONTROLLER_NAMES
        require(all(c in known for c in self.controllers) and self.controllers, "controllers",
                "names among " + ", ".join(known), list(self.controllers))
        require(len(self.scenarios) >= 1, "scenarios", "at least one scenario")
        require(len({v.name for v in self.variants}) == len(self.variants), "variants", "distinct names")
        require(self.duration_s >= 0, "duration_s", "a number >= 0 (0: the scenario's)", self.duration_s)
        _require_settings(self.settings)
        for driver in self.drivers:
            require(not driver or bool(NAME_PATTERN.fullmatch(driver_name(driver))), "drivers",
                    f"profile names or files whose name (without .json) is {NAME_FORM}", driver)
        labels = [driver_name(d) if d else "own" for d in self.drivers]
        require(len(set(labels)) == len(labels), "drivers",
                "distinct names (a file counts by its stem, \"\" as own)", list(self.drivers))
        require(len(self.seed_list) <= MAX_SEEDS and all(0 <= s <= MAX_SEED for s in self.seed_list), "seeds",
                f"at most {MAX_SEEDS} integers from 0 to {MAX_SEED}", list(self.seed_list)[:5])
        require(len(set(self.seed_list)) == len(self.seed_list), "seeds", "distinct seeds", list(self.seed_list))
        cells = len(self.scenarios) * len(self.controllers) * len(self.drivers) * len(self.variants) * len(
            self.seed_values())
        require(cells <= MAX_EPISODES, "(the grid)", f"at most {MAX_EPISODES} episodes", cells)

    def seed_values(self) -> list[int]:
        return list(self.seed_list) or list(range(self.seeds.start, self.seeds.start + self.seeds.count))

    def cells(self) -> list[tuple[str, str, Variant]]:
        """Every (scenario, driver, variant) combination, whose scenario is one episode per controller and seed."""
        return [(scenario, driver, variant) for scenario in self.scenarios for driver in self.drivers
                for variant in self.variants]

    def tasks(self, source: str = "the grid") -> list[EpisodeTask]:
        """One episode task per cell of the grid, its scenario resolved and validated.

        Parameters
        ----------
        source : str
            Names the grid in messages (its file).

        Raises
        ------
        InputError
            If a cell's scenario, overrides, driver or duration is not valid.
        """
        tasks, labels = [], scenario_labels(self.scenarios)  # two unnamed road.toml files get distinct labels
        for scenario, driver, variant in self.cells():
            loaded = self._scenario(scenario, driver, variant, source)
            checked_name(labels[scenario], f"scenario {scenario!r}: name")
            try:
                loaded = with_overrides(loaded, duration_s=self.duration_s or None)
            except InputError as exc:
                raise InputError(f"{source}: duration_s = {self.duration_s:g} for scenario {scenario}: {exc}") from None
            label = f"{variant.name}:{driver_name(driver) if driver else 'own'}:{labels[scenario]}"  # checked above
            for controller in self.controllers:
                resolved = with_overrides(loaded, controller=controller)
                tasks.extend(EpisodeTask(resolved, seed, label) for seed in self.seed_values())
        return tasks

    def _scenario(self, scenario: str, driver: str, variant: Variant, source: str):
        """A cell's scenario with the grid's settings, the variant's and the driver applied.

        A setting that the scenario refuses is reported by its key in the grid file
        (``settings[0]``, ``variants[1].settings[0]``), the first one that breaks it.
        """
        index = self.variants.index(variant)
        keyed = [(f"settings[{i}]", s) for i, s in enumerate(self.settings)] + \
                [(f"variants[{index}].settings[{i}]", s) for i, s in enumerate(variant.settings)]
        settings = tuple(s for _, s in keyed) + ((f"driver.profile={toml_string(driver)}",) if driver else ())
        try:
            return load_scenario(scenario, settings)
        except InputError as exc:
            failure = exc
        for n, (key, setting) in enumerate(keyed, start=1):  # the first setting after which the scenario fails
            try:
                load_scenario(scenario, settings[:n])
            except InputError as exc:  # (the scenario alone was read by scenario_labels)
                given = f"{scenario_path(scenario)} (with --set {' '.join(settings[:n])}): "
                detail = str(exc).removeprefix(given)
                raise InputError(f"{source}: '{key}' = {setting!r} does not fit scenario {scenario}: "
                                 f"{detail}") from None
        raise failure  # the scenario itself, or the driver, names the problem


def driver_name(driver: str) -> str:
    """The name a grid's driver gives its files: a profile's name, or a profile file's stem."""
    return Path(driver).stem if driver.endswith(".json") or "/" in driver or "\\" in driver else driver


def toml_string(text: str) -> str:
    """``text`` as a TOML basic string, every quote, backslash and control character escaped."""
    escaped = json.dumps(text, ensure_ascii=False)  # JSON's escapes (\" \\ \n \uXXXX) are TOML's too
    return escaped.replace("\x7f", "\\u007f")


def load_grid(path: Path) -> Grid:
    data = read_toml(path)
    keys = [f.name for f in fields(Grid) if f.name != "seed_list"]  # internal: a list of seeds is given as seeds
    unknown = next((key for key in data if key not in keys), None)
    if unknown is not None:
        raise InputError(f"{path}: unknown key '{unknown}' (expected one of: {', '.join(keys)})")
    if isinstance(data.get("seeds"), list):  # a plain list of seeds is allowed too
        for i, seed in enumerate(data["seeds"]):  # named as the file has it, not as the internal seed_list
            if isinstance(seed, bool) or not isinstance(seed, int):
                raise InputError(f"{path}: 'seeds[{i}]': expected an integer from 0 to {MAX_SEED}, got {seed!r}")
        data["seed_list"] = data.pop("seeds")
    return build(Grid, data, str(path))


def summary_table(summary: pd.DataFrame) -> pd.DataFrame:
    """Mean mpg, distance and safety by variant (the ``scenario`` column) and controller."""
    grouped = summary.groupby(["scenario", "controller"])
    return pd.DataFrame({
        "mpg": grouped["mpg"].mean(), "mpg_std": grouped["mpg"].std(), "distance_m": grouped["distance_m"].mean(),
        "runs": grouped["seed"].nunique(), "red_violations": grouped["red_violations"].sum(),
        "collisions": grouped["collisions"].sum(), "solve_ms_median": grouped["solve_ms_median"].median()})
