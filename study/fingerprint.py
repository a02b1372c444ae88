"""A configuration's fingerprint: its hash, and the first setting in which two configurations differ.

A rerun into a folder keeps what was recorded with the same configuration and refuses,
naming one setting, what was recorded with another (``reproduce`` and ``sweep``'s
episodes, docs/design.md §6; a cohort's participants, §13.2).
"""

import hashlib
import json

ABSENT = object()
"""A setting one of two configurations does not have."""


def configuration_hash(configuration: dict) -> str:
    """SHA-256 of a configuration in canonical JSON (sorted keys; ``20`` and ``20.0`` alike)."""
    text = json.dumps(canonical(configuration), sort_keys=True, separators=(",", ":"), allow_nan=True)
    return hashlib.sha256(text.encode("utf-8")).hexdigest()


def canonical(value):
    """``value`` with tuples as lists, keys as strings and integers as floats (JSON's view of it)."""
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, int) and not isinstance(value, bool):
        return float(value)
    return value


def first_difference(before: dict, now: dict) -> tuple[str, object, object] | None:
    """The first dotted key whose value differs between two nested mappings, with both
    values (:data:`ABSENT` where a side lacks it); ``None`` when they agree."""
    old_flat, new_flat = flat(before), flat(now)
    for key in list(new_flat) + [k for k in old_flat if k not in new_flat]:
        old, new = old_flat.get(key, ABSENT), new_flat.get(key, ABSENT)
        if old is ABSENT or new is ABSENT or canonical(old) != canonical(new):
            return key, old, new
    return None


def flat(tree, prefix: str = "") -> dict:
    """A nested mapping as ``{dotted.key: value}``."""
    if not isinstance(tree, dict):
        return {prefix: tree}
    pairs = {}
    for key, value in tree.items():
        pairs.update(flat(value, f"{prefix}.{key}" if prefix else str(key)))
    return pairs


def short(value) -> str:
    """A value for a one-line message, in JSON, cut to 60 characters."""
    text = "(absent)" if value is ABSENT else json.dumps(value, allow_nan=True)
    return text if len(text) <= 60 else text[:57] + "..."
