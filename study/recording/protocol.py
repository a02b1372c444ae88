"""A session protocol's structure: a practice block and counterbalanced experimental blocks.

Each block has a condition: ``none`` (no advice), ``passive`` (advice that ignores the
driver's errors), ``personalised`` (SMPC with the participant's chain, learned online
from the population prior), or ``paper-smpc`` (SMPC with the paper's chain). The order
of the experimental blocks follows a balanced Latin square (Williams design) indexed by
the participant's number, so that every block appears in every position and follows
every other block equally often across participants.

Only the structure lives here, which the recorder and the analysis both need; loading a
protocol from TOML and checking it against scenarios and the planner is
:mod:`study.lab.protocol`'s.
"""

import re
from dataclasses import dataclass

from drivermodel.excitation import MAX_PEAK_MPS
from sim.validation import require
from study.errors import InputError
from study.instruments import INSTRUMENTS
from study.names import MAX_SEED, NAME_FORM, NAME_PATTERN
from study.recording.bids import participant_label

CONDITIONS = ("none", "passive", "personalised", "paper-smpc")
ADVICE_MODES = ("followable", "planned", "legacy")
"""How advice is shown (docs/design.md §11.5, §11.7): ``followable`` shows the plan's speed
``preview_s`` ahead with its band and a cue with hysteresis, and the session learns the
participant's own bins and response; ``planned`` shows the marker the plan itself decides
for a participant who tracks it (the MPC's marker formulation), with the same band, cue
and learning; ``legacy`` shows the speed after one control step (Eq. 1) and the cue of
applied against advised control, on the population's bins."""
EACH_BLOCK = "each-block"
"""``after``'s value that asks the questionnaires after every experimental block (not the practice)."""
VIEWS = ("driver", "top")
"""How the HUD draws the road: from the driver's seat, or top-down (``study.lab.hud``)."""

LEAD_DRIVING = ("glosa", "none")
"""How the simulated car ahead drives: on GLOSA's SPaT advice, or without SPaT, as the
``none`` controller's driver (docs/design.md §7)."""
MAX_BLOCKS = 100
"""The most experimental blocks a protocol may have: a block's position in its session is at most this."""
MAX_BLOCK_S = 3600.0
"""The longest block (s): an hour of driving, longer than any session a participant can give."""
MAX_BLOCK_DISTANCE_M = 200_000.0
"""The longest block by distance (m): more than an hour at the vehicle's top speed."""
MAX_FUEL_COUNT_S = 600.0
"""The longest fuel count (s of modelled driving under each model): its drives come before the block."""
MAX_LOOK_PAST_S = 10.0
"""The longest look past the next light (s): a plan looks past a green it crosses within this."""
PREVIEW_RANGE_S = (1.5, 3.0)
"""How far ahead the followable advice may look: past the ~1.2 s where preview stops
helping a tracker, short enough that the plan's speed there still follows from what the
driver does now."""
MAX_PLANNER_SETTINGS = 100
"""The most planner settings a protocol may have: each is applied to every block's scenario."""
MAX_PRIOR_STRENGTH = 1e6
"""The strongest prior (pseudo-observations per row): some thousand times the transitions
of an hour's block, so the prior then decides alone, with counts that stay finite."""
MAX_LEAD_GAP_M = 1000.0
"""The farthest a simulated car ahead may start (m): beyond it, it is no car ahead."""
MAX_NAME_CHARS = 100
"""The longest protocol name (characters): it is recorded in every run's sidecar."""
MAX_TEXT_CHARS = 2000
"""The longest description or block instructions (characters): a screenful of text."""
MAX_PLAN_TRACE_S = 5.0
"""The longest trace of the plan the HUD draws (s): the lab planner's horizon (10 steps of 0.5 s)."""


def require_text(text: str, field: str, max_chars: int) -> None:
    """InvalidField unless ``text`` is at most ``max_chars`` printable characters, line
    breaks allowed: what the HUD can draw and a sidecar can hold."""
    require(isinstance(text, str) and len(text) <= max_chars, field, f"a text of at most {max_chars} characters",
            f"{len(text)} characters" if isinstance(text, str) else text)
    bad = next((c for c in text if not (c.isprintable() or c == "\n")), None)
    require(bad is None, field, "printable characters and line breaks", f"the character {bad!r}")



@dataclass(frozen=True)
class Block:
    """One block of driving.

    Attributes
    ----------
    name : str
        Part of the block's screenshot file names, so a name of :data:`study.names.NAME_PATTERN`
        (no separators or ``..`` can reach a path).
    condition : str
        One of :data:`CONDITIONS`.
    scenario : str
        Road, lights and vehicle: a shipped scenario name or file.
    seed : int
        The lights' seed; blocks with the same seed meet the same lights.
    duration_s : float
        The block ends after this long ...
    distance_m : float
        ... or once this far is driven (0: duration only) ...
    end_at_m : float
        ... or once the car reaches this position on the road (m from the start; 0: no
        place), so that every condition covers the same road (docs/design.md §7).
    instructions : str
        Shown before the block.
    """

    name: str = "block"
    condition: str = "passive"
    scenario: str = "paper-1"
    seed: int = 1
    duration_s: float = 300.0
    distance_m: float = 0.0
    end_at_m: float = 0.0
    instructions: str = ""

    def __post_init__(self):
        require(isinstance(self.name, str) and NAME_PATTERN.fullmatch(self.name) is not None, "name", NAME_FORM,
                self.name)
        require(self.condition in CONDITIONS, "condition", "one of " + ", ".join(CONDITIONS), self.condition)
        require(0 <= self.seed <= MAX_SEED, "seed", f"an integer from 0 to {MAX_SEED}", self.seed)
        require(0 < self.duration_s <= MAX_BLOCK_S, "duration_s", f"a number in (0, {MAX_BLOCK_S:g}] (s)",
                self.duration_s)
        require(0 <= self.distance_m <= MAX_BLOCK_DISTANCE_M, "distance_m",
                f"a number in [0, {MAX_BLOCK_DISTANCE_M:g}] (m)", self.distance_m)
        require(0 <= self.end_at_m <= MAX_BLOCK_DISTANCE_M, "end_at_m",
                f"a position in [0, {MAX_BLOCK_DISTANCE_M:g}] (m; 0: no place)", self.end_at_m)
        require_text(self.instructions, "instructions", MAX_TEXT_CHARS)


@dataclass(frozen=True)
class Protocol:
    """A whole session.

    Attributes
    ----------
    name, description : str
    practice : Block
        Driven first, always.
    blocks : tuple of Block
        The experimental blocks, counterbalanced.
    counterbalance : str
        ``latin`` (balanced Latin square by participant number) or ``fixed``.
    population_profile : str
        The prior of personalisation (shipped name or file).
    prior_strength : float
        Its pseudo-observations per row.
    lead_vehicle_gap_m : float
        A simulated car starts this far ahead (0: drive alone).
    lead_vehicle_driving : str
        How that car drives, one of :data:`LEAD_DRIVING`: ``glosa`` follows the lights'
        SPaT (and so hands it to a participant who follows it), ``none`` drives as the
        ``none`` controller's driver does, without SPaT.
    advice : str
        One of :data:`ADVICE_MODES` (``driverloop session --advice`` overrides it).
    preview_s : float
        How far ahead the followable advice previews the plan's speed (s), within
        :data:`PREVIEW_RANGE_S` and the planner's horizon.
    excitation_mps : float
        Peak of the known multisine added to the planned advice's marker in the practice
        block (``drivermodel.excitation``; 0: none), from which the participant's tracking
        is identified in closed loop (docs/design.md §11.8).
    excitation_in_blocks : bool
        Add it in the experimental blocks too (their identification refreshes the model).
    fuel_count_s : float
        The gate's fuel count before each personalised block: how much of the block (s, at
        most :data:`MAX_FUEL_COUNT_S`; at most the block) the participant, as their own
        tracking of the marker predicts them, drives under each model; the personal model
        plans only in a block it wins, and without a usable tracking it loses
        (docs/design.md §11.9). 0: the held-out count alone decides.
    look_past_s : float
        The plan works towards the light after the next once the car will have crossed the
        next one's green within this long (s, at most :data:`MAX_LOOK_PAST_S`; 0: always the
        next light, as the paper does; ``sim.lights.Road.light_to_plan_for``, docs/design.md
        §3.4).
    marker_share : float
        The followable marker is drawn this share, in (0, 1], of the way from the needle to
        the plan's speed ``preview_s`` ahead, its band carried along (1: the plan's speed
        itself; docs/design.md §11.5).
    plan_trace_s : float
        The HUD draws the speeds the plan asks for over the next this long, as a short trace
        beside the cue (s, at most :data:`MAX_PLAN_TRACE_S`; 0: no trace; docs/design.md
        §11.5). The legacy advice has no plan to draw.
    view : str
        How the HUD draws the road, one of :data:`VIEWS`: ``driver``, from the driver's seat
        with the head-up display over it, or ``top``, the top-down strip (docs/design.md §11.10).
    questionnaires : tuple of str
        The instruments asked after a block, in this order: ids of
        :data:`study.instruments.INSTRUMENTS` (docs/recording.md §8). Empty: none.
    after : str or tuple of str
        After which blocks they are asked: :data:`EACH_BLOCK` (every experimental block),
        or the names of the blocks (the practice's may be among them). A block ended
        early is never asked about.
    planner_settings : tuple of str
        ``key=value`` scenario overrides for the lab's MPC (as ``--set``). The default
        plans with the 16 most probable paths (a fixed tree size keeps the solve time
        steady, which a real-time session needs) and caps the advice by the safe
        car-following rule, with a safe speed that allows for a person's 1 s reaction, and
        penalises changes of the advice (c5 = 1, measured: docs/design.md §11.5).
    """

    name: str = "protocol"
    description: str = ""
    practice: Block = Block(name="practice", duration_s=60.0)
    blocks: tuple[Block, ...] = ()
    counterbalance: str = "latin"
    population_profile: str = "paper-scenario-1"
    prior_strength: float = 10.0
    lead_vehicle_gap_m: float = 40.0
    lead_vehicle_driving: str = "glosa"
    advice: str = "followable"
    preview_s: float = 2.0
    excitation_mps: float = 0.0
    excitation_in_blocks: bool = False
    fuel_count_s: float = 0.0
    look_past_s: float = 0.0
    marker_share: float = 1.0
    plan_trace_s: float = 0.0
    view: str = "driver"
    questionnaires: tuple[str, ...] = ()
    after: str | tuple[str, ...] = EACH_BLOCK
    planner_settings: tuple[str, ...] = ('controller.mpc.tree.method="most_probable"', "controller.mpc.tree.k=16",
                                         "controller.mpc.safety_filter=true", "controller.glosa.reaction_s=1.0",
                                         "controller.mpc.weights.advice_change=1.0")

    def __post_init__(self):
        require_text(self.name, "name", MAX_NAME_CHARS)
        require_text(self.description, "description", MAX_TEXT_CHARS)
        require(1 <= len(self.blocks) <= MAX_BLOCKS, "blocks", f"1 to {MAX_BLOCKS} experimental blocks")
        require(self.counterbalance in ("latin", "fixed"), "counterbalance", "latin or fixed", self.counterbalance)
        require(0 <= self.prior_strength <= MAX_PRIOR_STRENGTH, "prior_strength",
                f"a number in [0, {MAX_PRIOR_STRENGTH:g}] (pseudo-observations per row)", self.prior_strength)
        require(0 <= self.lead_vehicle_gap_m <= MAX_LEAD_GAP_M, "lead_vehicle_gap_m",
                f"a gap in [0, {MAX_LEAD_GAP_M:g}] m (0: no car ahead)", self.lead_vehicle_gap_m)
        require(self.lead_vehicle_driving in LEAD_DRIVING, "lead_vehicle_driving",
                "one of " + ", ".join(LEAD_DRIVING), self.lead_vehicle_driving)
        require(self.advice in ADVICE_MODES, "advice", " or ".join(ADVICE_MODES), self.advice)
        require(0 <= self.excitation_mps <= MAX_PEAK_MPS, "excitation_mps", f"a speed in [0, {MAX_PEAK_MPS}] m/s",
                self.excitation_mps)
        require(0 <= self.fuel_count_s <= MAX_FUEL_COUNT_S, "fuel_count_s",
                f"a duration in [0, {MAX_FUEL_COUNT_S:g}] s", self.fuel_count_s)
        require(0 <= self.look_past_s <= MAX_LOOK_PAST_S, "look_past_s", f"a duration in [0, {MAX_LOOK_PAST_S:g}] s",
                self.look_past_s)
        require(0 < self.marker_share <= 1, "marker_share", "a share in (0, 1]", self.marker_share)
        require(0 <= self.plan_trace_s <= MAX_PLAN_TRACE_S, "plan_trace_s",
                f"a duration in [0, {MAX_PLAN_TRACE_S:g}] s", self.plan_trace_s)
        require(self.view in VIEWS, "view", " or ".join(VIEWS), self.view)
        known = ", ".join(INSTRUMENTS)
        for i, instrument in enumerate(self.questionnaires):
            require(instrument in INSTRUMENTS, f"questionnaires[{i}]", f"one of {known}", instrument)
        require(len(set(self.questionnaires)) == len(self.questionnaires), "questionnaires",
                "each instrument once", list(self.questionnaires))
        names = [b.name for b in (self.practice, *self.blocks)]
        require(not self.questionnaires or len(set(names)) == len(names), "blocks",
                "blocks of distinct names when questionnaires are asked (their answers are kept by block)",
                ", ".join(names))
        if isinstance(self.after, str):
            require(self.after == EACH_BLOCK, "after", f'"{EACH_BLOCK}" or a list of block names', self.after)
        else:
            require(len(self.after) > 0 and len(set(self.after)) == len(self.after), "after",
                    "a list of block names, each once", list(self.after))
            for i, name in enumerate(self.after):
                require(name in names, f"after[{i}]", "the name of one of the protocol's blocks (" + ", ".join(names)
                        + ")", name)
        require(len(self.planner_settings) <= MAX_PLANNER_SETTINGS, "planner_settings",
                f"at most {MAX_PLANNER_SETTINGS} settings", f"{len(self.planner_settings)} settings")
        low_s, high_s = PREVIEW_RANGE_S
        require(low_s <= self.preview_s <= high_s, "preview_s", f"a number in [{low_s:g}, {high_s:g}] (s)",
                self.preview_s)

    def asked_after(self, block: Block, practice: bool) -> tuple[str, ...]:
        """The instruments asked after ``block`` (the practice block if ``practice``), in order."""
        if self.after == EACH_BLOCK:
            return () if practice else self.questionnaires
        return self.questionnaires if block.name in self.after else ()

    def groups(self) -> int:
        """How many different orders the counterbalancing uses."""
        n = len(self.blocks)
        return 1 if self.counterbalance == "fixed" else (n if n % 2 == 0 else 2 * n)

    def order_for(self, participant_number: int) -> tuple[int, tuple[Block, ...]]:
        """The counterbalancing group and the blocks in the order this participant drives them."""
        if self.counterbalance == "fixed":
            return 0, self.blocks
        group = participant_number % self.groups()
        return group, tuple(self.blocks[i] for i in williams_order(len(self.blocks), group))


def williams_order(n: int, row: int) -> list[int]:
    """Row ``row`` of a balanced Latin square of ``n`` treatments (Williams, 1949).

    For even ``n`` the ``n`` rows balance first-order carry-over; for odd ``n`` the second
    ``n`` rows are the first ``n`` reversed.
    """
    base = [0] + [(i + 1) // 2 if i % 2 == 1 else n - i // 2 for i in range(1, n)]
    order = [(b + row) % n for b in base]
    return order[::-1] if n % 2 == 1 and (row // n) % 2 == 1 else order


def participant_number(participant: str) -> int:
    """The number in a participant id (``P07`` is 7), which picks the counterbalancing group."""
    digits = re.findall(r"[0-9]+", participant_label(participant))
    if not digits:
        raise InputError(f"--participant {participant!r}: expected an id with a number (e.g. P07), "
                         "which picks the block order")
    return int(digits[-1])
