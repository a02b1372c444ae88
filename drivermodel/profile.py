"""Driver profiles: a driver's error bins and Markov chain, as JSON (docs/design.md §4).

Schema ``driverloop.profile/1``::

    {"schema": "driverloop.profile/1", "driver_id": str,
     "bins": {"values_mps2": [...], "edges_mps2": [...]},
     "Q": [[...]], "counts": [[...]], "prior": {...}, "n_samples": int,
     "intervals": {"level": 0.95, "lower": [[...]], "upper": [[...]]},
     "sources": [...], "created": str, "software_version": str, ...}

Loading validates every field and raises :class:`ProfileError` naming the field;
profiles are JSON only, never pickle or eval. Extra fields (``description``,
``illustrative``, ``diagnostics``) are kept as they are. A profile file larger than
:data:`MAX_PROFILE_BYTES` (16 MiB; a fitted profile takes a few kB) is refused
before it is parsed, one whose top level is not a JSON object, one whose lists and
objects nest more than :data:`MAX_PROFILE_DEPTH` deep, and one holding an integer with
more digits than Python converts (``sys.get_int_max_str_digits()``, 4300 by default)
before it is validated, with a :class:`ProfileError` naming the file (and the field)
like any other bad profile.
"""

import json
import math
import os
import sys
from dataclasses import dataclass, field
from datetime import datetime, timezone
from pathlib import Path

import numpy as np

from driverloop_data import resource
from drivermodel.bins import ErrorBins
from drivermodel.chain import MarkovChain
from sim import software_version
from sim.files import FOLDER, MISSING, NOT_REGULAR, TOO_LARGE, UnreadableFile, read_bounded, write_json_atomically
from sim.validation import InvalidField

SCHEMA = "driverloop.profile/1"
SHIPPED_PROFILES = ("paper-scenario-1", "paper-scenario-2", "heavy-footed", "over-correcting", "persistent")
MAX_PROFILE_BYTES = 16 * 1024 * 1024
"""The largest profile file read: a 5-bin profile with diagnostics takes about 5 kB."""
MAX_PROFILE_DEPTH = 32
"""The deepest nesting of lists and objects read (a profile needs 4: diagnostics in an object)."""
MAX_DRIVER_ID_CHARS = 200
"""A driver id is a label of at most this many printable characters on one line; it names no file."""
REQUIRED = ("schema", "driver_id", "bins", "Q", "counts", "prior", "n_samples", "intervals", "sources", "created",
            "software_version")


class ProfileError(ValueError):
    """A profile file that cannot be read; the message is one line naming the file and field."""


@dataclass(frozen=True, eq=False)
class DriverProfile:
    """A driver's error model with its evidence.

    Attributes
    ----------
    driver_id : str
    bins : ErrorBins
    chain : MarkovChain
        Q, the posterior-mean transition matrix.
    counts : array (n, n)
        Observed transitions a -> b.
    prior : dict
        How the prior was formed (``kind``, ``strength``, and its ``matrix``).
    n_samples : int
        Error samples the profile was fitted from.
    lower, upper : array (n, n)
        Credible interval of each entry of Q, at ``interval_level``.
    sources : list of str
        What it was fitted from.
    created, software_version : str
    extra : dict
        Further fields, kept as they are (description, illustrative, diagnostics...).
    """

    driver_id: str
    bins: ErrorBins
    chain: MarkovChain
    counts: np.ndarray
    prior: dict
    n_samples: int
    lower: np.ndarray
    upper: np.ndarray
    sources: list
    created: str
    software_version: str
    interval_level: float = 0.95
    extra: dict = field(default_factory=dict)

    def to_json(self) -> dict:
        return {
            "schema": SCHEMA,
            "driver_id": self.driver_id,
            "bins": {"values_mps2": self.bins.values_mps2.tolist(), "edges_mps2": self.bins.edges_mps2.tolist()},
            "Q": self.chain.transition.tolist(),
            "counts": np.asarray(self.counts).tolist(),
            "prior": self.prior,
            "n_samples": int(self.n_samples),
            "intervals": {"level": self.interval_level, "lower": self.lower.tolist(), "upper": self.upper.tolist()},
            "sources": list(self.sources),
            "created": self.created,
            "software_version": self.software_version,
            **self.extra,
        }


def now_iso() -> str:
    return datetime.now(timezone.utc).isoformat(timespec="seconds")


def known_profile(bins: ErrorBins, chain: MarkovChain, driver_id: str, sources: list, **extra) -> DriverProfile:
    """A profile whose Q is given, not estimated: no counts, intervals collapsed onto Q."""
    q = chain.transition
    return DriverProfile(driver_id, bins, chain, np.zeros_like(q, dtype=int), {"kind": "none"}, 0, q.copy(),
                         q.copy(), sources, now_iso(), software_version(), extra=extra)


def profile_path(name_or_path: str | os.PathLike) -> Path:
    """A shipped profile by name (e.g. ``paper-scenario-1``), or the path given."""
    if str(name_or_path) in SHIPPED_PROFILES:
        return Path(str(resource(f"profiles/{name_or_path}.json")))
    return Path(name_or_path)


def load_profile(name_or_path: str | os.PathLike) -> DriverProfile:
    """Read and validate a profile; raises :class:`ProfileError` with a one-line message."""
    path = profile_path(name_or_path)
    try:
        data = read_bounded(path, MAX_PROFILE_BYTES)
    except UnreadableFile as exc:
        if exc.problem == MISSING:
            raise ProfileError(f"{path}: no such profile file") from None
        if exc.problem == TOO_LARGE:
            raise ProfileError(f"{path}: larger than {MAX_PROFILE_BYTES // (1024 * 1024)} MiB, "
                               "too large for a profile") from None
        reason = {FOLDER: "is a folder", NOT_REGULAR: "not a regular file"}.get(exc.problem, exc.detail)
        raise ProfileError(f"{path}: cannot read the profile ({reason})") from None
    too_deep = ProfileError(f"{path}: lists or objects nested more than {MAX_PROFILE_DEPTH} deep, "
                            "too deep for a profile")
    try:
        doc = json.loads(data.decode("utf-8"), parse_int=_json_integer)
    except UnicodeDecodeError:
        raise ProfileError(f"{path}: not UTF-8 text") from None
    except json.JSONDecodeError as exc:
        raise ProfileError(f"{path}: not JSON ({exc})") from None
    except RecursionError:
        raise too_deep from None
    if not isinstance(doc, dict):
        raise ProfileError(f"{path}: expected a JSON object (a profile), got {_json_kind(doc)}")
    if _depth(doc) > MAX_PROFILE_DEPTH:
        raise too_deep
    if (where := _first_overlong_integer(doc)) is not None:
        field_name, number = where
        raise ProfileError(f"{path}: '{field_name}': expected a number of at most {number.limit} digits, "
                           f"got one of {number.digits} digits")
    try:
        return parse_profile(doc)
    except InvalidField as exc:
        raise ProfileError(f"{path}: '{exc.field}': expected {exc.expected}"
                           + ("" if exc.got is None else f", got {_short(exc.got)}")) from None


def parse_profile(doc) -> DriverProfile:
    """A profile from its parsed JSON; raises :class:`InvalidField` naming the field."""
    if not isinstance(doc, dict):
        raise InvalidField("(top level)", "a JSON object")
    for name in REQUIRED:
        if name not in doc:
            raise InvalidField(name, "a field present (it is missing)")
    if doc["schema"] != SCHEMA:
        raise InvalidField("schema", f"'{SCHEMA}'", doc["schema"])
    driver_id = doc["driver_id"]
    if (not isinstance(driver_id, str) or not driver_id.strip() or len(driver_id) > MAX_DRIVER_ID_CHARS
            or not driver_id.isprintable()):
        raise InvalidField("driver_id", f"1 to {MAX_DRIVER_ID_CHARS} printable characters on one line", driver_id)
    bins_doc = doc["bins"]
    if not isinstance(bins_doc, dict) or "values_mps2" not in bins_doc or "edges_mps2" not in bins_doc:
        raise InvalidField("bins", "an object with values_mps2 and edges_mps2")
    values = _numbers(bins_doc["values_mps2"], "bins.values_mps2", ndim=1)
    try:
        bins = ErrorBins(values)
    except InvalidField as exc:
        raise InvalidField("bins.values_mps2", exc.expected, exc.got) from None
    edges = _numbers(bins_doc["edges_mps2"], "bins.edges_mps2", ndim=1)
    if edges.shape != bins.edges_mps2.shape or not np.allclose(edges, bins.edges_mps2, atol=1e-9):
        raise InvalidField("bins.edges_mps2", "the outer values and the midpoints between values",
                           edges.tolist())
    n = bins.size
    q = _numbers(doc["Q"], "Q", ndim=2)
    if q.shape != (n, n):
        raise InvalidField("Q", f"a {n}x{n} matrix to match the bins", list(q.shape))
    try:
        chain = MarkovChain(q)
    except InvalidField as exc:
        raise InvalidField("Q", exc.expected, exc.got) from None
    counts = _numbers(doc["counts"], "counts", ndim=2)
    if counts.shape != (n, n) or np.any(counts < 0):
        raise InvalidField("counts", f"a {n}x{n} matrix of non-negative counts", list(counts.shape))
    if not isinstance(doc["prior"], dict):
        raise InvalidField("prior", "an object", doc["prior"])
    n_samples = doc["n_samples"]
    if isinstance(n_samples, bool) or not isinstance(n_samples, int) or n_samples < 0:
        raise InvalidField("n_samples", "an integer >= 0", n_samples)
    intervals = doc["intervals"]
    if not isinstance(intervals, dict) or "lower" not in intervals or "upper" not in intervals:
        raise InvalidField("intervals", "an object with lower and upper")
    lower = _numbers(intervals["lower"], "intervals.lower", ndim=2)
    upper = _numbers(intervals["upper"], "intervals.upper", ndim=2)
    for name, a in (("intervals.lower", lower), ("intervals.upper", upper)):
        if a.shape != (n, n) or np.any((a < 0) | (a > 1)):
            raise InvalidField(name, f"a {n}x{n} matrix with entries in [0, 1]", list(a.shape))
    if np.any(lower > upper + 1e-12):
        raise InvalidField("intervals", "lower <= upper in every cell")
    level = intervals.get("level", 0.95)
    if isinstance(level, bool) or not isinstance(level, int | float) or not 0 < level < 1:
        raise InvalidField("intervals.level", "a number in (0, 1)", level)
    if not isinstance(doc["sources"], list):
        raise InvalidField("sources", "a list", doc["sources"])
    for name in ("created", "software_version"):
        if not isinstance(doc[name], str):
            raise InvalidField(name, "a string", doc[name])
    extra = {k: v for k, v in doc.items() if k not in REQUIRED}
    return DriverProfile(doc["driver_id"], bins, chain, counts, doc["prior"], n_samples, lower, upper,
                         list(doc["sources"]), doc["created"], doc["software_version"], float(level), extra)


def save_profile(profile: DriverProfile, path: str | os.PathLike) -> Path:
    """Write a profile atomically (a crash never leaves half a file)."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    write_json_atomically(path, profile.to_json(), indent=2, allow_nan=False)
    return path


def _numbers(value, name: str, ndim: int) -> np.ndarray:
    """A numeric array of ``ndim`` dimensions from JSON lists, rejecting NaN, strings and ragged rows."""
    expected = "a list of numbers" if ndim == 1 else "a list of equal-length rows of numbers"
    if not isinstance(value, list) or (ndim == 2 and not all(isinstance(r, list) for r in value)):
        raise InvalidField(name, expected)
    flat = value if ndim == 1 else [x for row in value for x in row]
    if not all(isinstance(x, int | float) and not isinstance(x, bool) for x in flat):
        raise InvalidField(name, expected)
    if not all(math.isfinite(x) for x in flat):
        raise InvalidField(name, "finite numbers (no NaN or infinity)")
    if ndim == 2 and len({len(r) for r in value}) > 1:
        raise InvalidField(name, expected)
    return np.array(value, dtype=float).reshape((len(value), -1) if ndim == 2 else (-1,))


def _depth(doc) -> int:
    """How deeply lists and objects nest in a parsed JSON document (without recursion)."""
    deepest, stack = 0, [(doc, 1)]
    while stack:
        value, depth = stack.pop()
        children = value.values() if isinstance(value, dict) else value if isinstance(value, list) else None
        if children is None:
            continue
        deepest = max(deepest, depth)
        if depth <= MAX_PROFILE_DEPTH:
            stack.extend((child, depth + 1) for child in children)
    return deepest


@dataclass(frozen=True)
class _OverlongInteger:
    """A JSON integer with more digits than Python converts (``sys.get_int_max_str_digits``), kept unconverted."""

    digits: int
    limit: int

    def __repr__(self) -> str:
        return f"a number of {self.digits} digits"


def _json_integer(text: str) -> int | _OverlongInteger:
    """``int(text)``, or an :class:`_OverlongInteger` marker that the caller reports with the field it is in."""
    try:
        return int(text)
    except ValueError:  # over the interpreter's integer-string conversion limit (4300 digits by default)
        return _OverlongInteger(len(text.lstrip("-")), sys.get_int_max_str_digits())


def _first_overlong_integer(doc) -> tuple[str, _OverlongInteger] | None:
    """The dotted field (``n_samples``, ``Q[0][1]``) and marker of an overlong integer in ``doc``, if any."""
    stack = [("", doc)]
    while stack:
        where, value = stack.pop()
        if isinstance(value, _OverlongInteger):
            return where or "(top level)", value
        if isinstance(value, dict):
            stack.extend((f"{where}.{key}" if where else str(key), child) for key, child in value.items())
        elif isinstance(value, list):
            stack.extend((f"{where}[{i}]", child) for i, child in enumerate(value))
    return None


def _json_kind(value) -> str:
    """The JSON name of a parsed value's type (``null``, ``a list``...), for messages."""
    if value is None:
        return "null"
    if isinstance(value, bool):
        return "a boolean"
    if isinstance(value, list):
        return "a list"
    if isinstance(value, str):
        return "a string"
    return "a number"


def _short(value) -> str:
    text = repr(value)
    return text if len(text) <= 60 else text[:57] + "..."
