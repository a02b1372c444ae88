"""Loading a session protocol from TOML and checking that every block can be driven.

The protocol's structure (:class:`~study.recording.protocol.Protocol`, its blocks,
conditions and counterbalancing) is :mod:`study.recording.protocol`'s; here it is read
(:func:`load_protocol`) and checked against the scenarios and the planner
(:func:`check_protocol`) before anything is recorded.
"""

from pathlib import Path

from driverloop_data import resource
from drivermodel.profile import ProfileError, load_profile
from study.configfile import build, read_toml
from study.errors import InputError
from study.lab.planner import PlannerSpec, planner_scenario
from study.recording.protocol import Block, Protocol
from study.scenario import load_scenario


def load_protocol(name_or_path: str | None) -> Protocol:
    """The shipped default protocol, or one read from TOML, checked whole (:func:`check_protocol`)."""
    path = Path(str(resource("protocols/default.toml"))) if name_or_path in (None, "default") else Path(name_or_path)
    return check_protocol(build(Protocol, read_toml(path), str(path)), str(path))


def check_duration(protocol: Protocol, duration_s: float | None) -> None:
    """InputError unless ``duration_s`` (``--duration``, which replaces every block's
    duration, the practice's too) is None or at least the shortest block each of
    ``protocol``'s blocks can drive (:func:`shortest_block_s`)."""
    if duration_s is None:
        return
    shortest = max(shortest_block_s(block) for block in (protocol.practice, *protocol.blocks))
    if duration_s < shortest - 1e-9:
        raise InputError(f"--duration: expected at least {shortest:g} s (one control step), got {duration_s:g}")


def shortest_block_s(block: Block) -> float:
    """The shortest ``block`` that can be driven (s): one control step of its scenario. A
    block shorter than the planner's horizon is planned over the whole horizon all the
    same, the road going on past the block's end (docs/design.md §7)."""
    return load_scenario(block.scenario).world.step_s


def check_protocol(protocol: Protocol, source: str) -> Protocol:
    """``protocol`` if every block of it can be driven, else InputError naming ``source`` and the key.

    Checked before anything is recorded: the population profile reads, and every block's
    scenario loads, lasts at least one control step (:func:`shortest_block_s`) and builds
    its condition's planner with the planner settings applied, whose horizon reaches as
    far as the advice previews (the fields themselves, seeds, the advice mode, are checked
    as the protocol is read).
    """
    try:
        load_profile(protocol.population_profile)
    except ProfileError as exc:
        raise InputError(f"{source}: population_profile: {exc}") from None
    for key, block in (("practice", protocol.practice),
                       *((f"blocks[{i}]", b) for i, b in enumerate(protocol.blocks))):
        try:
            shortest = shortest_block_s(block)  # the scenario loads
        except InputError as exc:
            raise InputError(f"{source}: {key}.scenario: {exc}") from None
        if block.duration_s < shortest - 1e-9:
            raise InputError(f"{source}: {key}.duration_s: expected at least {shortest:g} s (one control step), "
                             f"got {block.duration_s:g}")
        if block.condition == "none":
            continue
        for i, setting in enumerate(protocol.planner_settings):
            try:
                load_scenario(block.scenario, (setting,))
            except InputError as exc:
                raise InputError(f"{source}: planner_settings[{i}]: {exc}") from None
        try:
            planned = planner_scenario(PlannerSpec(block.scenario, block.condition, protocol.population_profile,
                                                   block.seed, protocol.planner_settings))
        except InputError as exc:
            raise InputError(f"{source}: {key}.condition {block.condition}: {exc}") from None
        horizon_s = planned.controller.mpc.horizon_steps * planned.world.step_s
        if protocol.preview_s > horizon_s + 1e-9:
            raise InputError(f"{source}: preview_s: expected at most the planner's horizon of {key} "
                             f"({horizon_s:g} s), got {protocol.preview_s:g}")
    return protocol
