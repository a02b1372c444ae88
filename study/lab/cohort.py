"""A cohort: N synthetic participants through a protocol, into one recordings root (docs/design.md §13.2).

Each participant is a task: a worker (a local process or a Dask worker, sharing no disk
with the client) runs their whole headless session on the fast path
(:meth:`study.lab.live.LiveSettings.unpaced`) into a private temporary root and returns
the files of their ``sub-<id>/`` folder; the client puts them in the root whole
(:class:`study.recording.cohort_root.CohortRoot`). Participants are numbered as in
``driverloop session`` and counterbalanced by their number, as the protocol says.
"""

import contextlib
import tempfile
import time
from dataclasses import asdict, dataclass
from pathlib import Path

from sim import software_version
from study.executor import run_all
from study.lab.inputs import DEFAULT_KEYBOARD_MODE
from study.lab.live import LiveSettings
from study.lab.participants import DEFAULT_KEYBOARD_READING
from study.lab.answering import AnswerScript
from study.lab.session import SessionOptions, run_session
from study.recording.bids import participant_label
from study.recording.cohort_root import CohortRoot
from study.recording.protocol import Protocol, participant_number

MAX_PARTICIPANT_NUMBER = 999
"""The highest participant number of a cohort (``P999``): more than any lab study recruits."""


@dataclass(frozen=True)
class CohortPlan:
    """What every participant of a cohort drives, and as whom.

    Attributes
    ----------
    protocol : Protocol
        With the advice mode chosen (``--advice``) already applied.
    protocol_source : str
        ``default`` or the protocol file given, as the runs' sidecars record it.
    synthetic : str
        ``keyboard``, ``pedal``, ``perfect``, ``human`` or ``markov:PROFILE``.
    keyboard_mode : str
        ``ramp`` or ``lever`` (a keyboard participant's keys).
    error_scale : tuple of (str, float)
        A planted effect (docs/design.md §12.5).
    duration_s : float or None
        Every block's duration, if it overrides the protocol's.
    keyboard_reading : str
        How a keyboard participant reads the advice
        (:data:`study.lab.participants.KEYBOARD_READINGS`).
    answer_script : AnswerScript or None
        Who answers the protocol's questionnaires (None: they are skipped).
    """

    protocol: Protocol
    protocol_source: str
    synthetic: str
    keyboard_mode: str = DEFAULT_KEYBOARD_MODE
    error_scale: tuple[tuple[str, float], ...] = ()
    duration_s: float | None = None
    keyboard_reading: str = DEFAULT_KEYBOARD_READING
    answer_script: AnswerScript | None = None

    def configuration(self) -> dict:
        """What a participant's recordings depend on (JSON-able): a participant recorded
        with another configuration is not this cohort's."""
        return {"protocol": asdict(self.protocol), "synthetic": self.synthetic,
                "keyboard_mode": self.keyboard_mode if self.synthetic == "keyboard" else None,
                "error_scale": dict(self.error_scale), "duration_s": self.duration_s,
                "software_version": software_version(),
                **({"keyboard_reading": self.keyboard_reading}  # absent as before there was a choice
                   if self.keyboard_reading != DEFAULT_KEYBOARD_READING else {}),
                **({"answers": self.answer_script.to_json()} if self.answer_script is not None else {})}


@dataclass(frozen=True)
class ParticipantTask:
    """One participant of a cohort, as sent to a worker."""

    participant: str
    plan: CohortPlan


@dataclass(frozen=True)
class ParticipantRecording:
    """A participant's session as a worker returns it.

    Attributes
    ----------
    participant : str
    group : int
        Their counterbalancing group.
    files : tuple of (str, bytes)
        Every file of their ``sub-<id>/`` folder: its path relative to the root, and its contents.
    worker_root : str
        The private root the worker recorded into (the fitted profile names its sources there).
    summary : tuple of (str, str, float)
        Each block's name, status and mpg, in the order driven.
    figures : tuple of dict
        Each block's ``travel_time_s``, ``distance_m`` and ``mpg_<model>`` under every fuel
        model (docs/design.md §3.10; "not available" without SUMO), in the same order.
    """

    participant: str
    group: int
    files: tuple[tuple[str, bytes], ...]
    worker_root: str
    summary: tuple[tuple[str, str, float], ...]
    figures: tuple[dict, ...] = ()


def participant_ids(count: int, first: int = 1) -> list[str]:
    """The labels of ``count`` participants numbered from ``first``: ``P01``, ``P02``, ... as ``session`` names them."""
    return [f"P{n:02d}" for n in range(first, first + count)]


def drive_participant(task: ParticipantTask) -> ParticipantRecording:
    """Run one participant's headless session into a private root and return its files (in a worker)."""
    plan = task.plan
    participant_label(task.participant)
    with tempfile.TemporaryDirectory(prefix="driverloop-cohort-") as tmp:
        root = Path(tmp).resolve()
        result = run_session(SessionOptions(
            participant=task.participant, session=1, out=root, protocol=plan.protocol,
            protocol_source=plan.protocol_source, headless=True, synthetic=plan.synthetic, input_kind="keyboard",
            device=0, calibration_file=root / "no-calibration.json", duration_s=plan.duration_s,
            live=LiveSettings.unpaced(plan.protocol), keyboard_mode=plan.keyboard_mode,
            error_scale=plan.error_scale, keyboard_reading=plan.keyboard_reading,
            questionnaires=plan.answer_script is not None, answer_script=plan.answer_script))
        folder = root / f"sub-{task.participant}"
        files = tuple((str(p.relative_to(root)), p.read_bytes()) for p in sorted(folder.rglob("*")) if p.is_file())
    summary = tuple((b.name, b.status, float(b.mpg)) for b in result.blocks)
    figures = tuple({"travel_time_s": b.travel_time_s, "distance_m": b.distance_m,
                     **{k: v for k, v in b.fuel_models.items() if k.startswith("mpg_")}} for b in result.blocks)
    return ParticipantRecording(task.participant, result.group, files, str(root), summary, figures)


@dataclass(frozen=True)
class CohortResult:
    """What a cohort did: the participants run now (with their recordings' summary), those
    kept from an earlier run, and those kept that another configuration recorded."""

    run: tuple[ParticipantRecording, ...]
    kept: tuple[str, ...]
    others_kept: tuple[str, ...]
    wall_s: float


def run_cohort(plan: CohortPlan, participants: list[str], root: Path, command: str, workers: int,
               scheduler: str | None = None, overwrite: bool = False) -> CohortResult:
    """Run every participant ``root`` does not already hold whole with this configuration.

    Participants run on ``workers`` local processes or on the Dask cluster at
    ``scheduler`` (:func:`study.executor.run_all`); each is put in the root as it
    arrives, so a cohort that is stopped keeps the participants it finished and a rerun
    resumes (:class:`study.recording.cohort_root.CohortRoot`).

    Raises
    ------
    InputError
        The root's cohort files or dataset files are not right, it holds another
        protocol's runs or, without ``overwrite``, participants of another configuration
        (:meth:`CohortRoot.check`): before anything is created or run.
    """
    started = time.perf_counter()
    runs_each = 1 + len(plan.protocol.blocks)
    groups = {p: plan.protocol.order_for(participant_number(p))[0] for p in participants}
    cohort = CohortRoot(root, plan.protocol.name, plan.configuration(), command)
    cohort.check(groups, runs_each, overwrite)  # every refusal before the lock, the record or a folder is made
    with cohort:
        pending = cohort.pending(participants, runs_each, overwrite)
        kept = [p for p in participants if p not in pending]
        others = cohort.other_configurations(participants)
        cohort.begin()
        for participant in kept:
            cohort.list_kept(participant, groups[participant])
        done = []
        tasks = [ParticipantTask(p, plan) for p in pending]
        with contextlib.closing(run_all(drive_participant, tasks, workers, "participants", scheduler,
                                        unit="participant")) as arriving:
            for _, recording in arriving:
                cohort.put(recording.participant, recording.group, recording.files, recording.worker_root)
                done.append(recording)
    return CohortResult(tuple(sorted(done, key=lambda r: participant_number(r.participant))), tuple(kept),
                        tuple(others), time.perf_counter() - started)
