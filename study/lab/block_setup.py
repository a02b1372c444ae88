"""What a session reads for each of its blocks before the first one starts.

A block's road, the target its plan works towards and its planner come from scenario
and profile files. The session reads them all at its start, into a :class:`BlockSetup`
per block, and nothing inside the running session reads a file again: a file changed or
removed while a participant drives changes nothing of the session (docs/design.md §7).
"""

from dataclasses import dataclass, replace

from assist.target import TargetSpeedConfig
from study.lab.planner import PlannerSpec, PlanningSetup, set_up_planning
from study.scenario import Scenario, load_scenario, with_overrides


@dataclass(frozen=True)
class BlockSetup:
    """One block's world, read before the session's first block.

    Attributes
    ----------
    scenario : Scenario
        The block's road, lights and vehicle (one vehicle).
    target : TargetSpeedConfig
        The Eq. 4 target of the planner's settings, recorded at every step.
    planning : PlanningSetup or None
        The block's planner; None for a block without advice.
    """

    scenario: Scenario
    target: TargetSpeedConfig
    planning: PlanningSetup | None

    def planning_with(self, driver_response: bool) -> PlanningSetup:
        """The block's planner, planning through the participant's response or not."""
        return replace(self.planning, driver_response=driver_response)


def set_up_block(block, population_profile: str, plan_settings: tuple[str, ...]) -> BlockSetup:
    """Read ``block``'s scenario and, when it advises, its planner (raises InputError)."""
    planning = None
    if block.condition != "none":
        planning = set_up_planning(PlannerSpec(block.scenario, block.condition, population_profile, block.seed,
                                               plan_settings))
    return BlockSetup(with_overrides(load_scenario(block.scenario), vehicles=1),
                      load_scenario(block.scenario, plan_settings).controller.target, planning)
