"""The MPC of a lab session, solving in its own process so it never stalls the HUD.

CasADi holds Python's GIL while it solves, so a thread would still stall rendering; a
separate process does not. The session sends, during control step k, an observation of
the state predicted for step k + 1 and, when personalising, the driver model to plan
with (the learner's :class:`drivermodel.personal.PlanningModel`: the participant's bins,
chain and response, docs/design.md §11.2-§11.4; ``None`` plans with the block's
configured model); the planner answers with the advice. The HUD polls the answer; if it is not there when step
k + 1 begins, the session uses the shifted previous plan and logs a late solve.

The planner process belongs to the session: it ignores Ctrl-C (the session ends it), an
error inside it is sent back and raised in the session as :class:`PlannerError`, and it
exits quietly when the session is gone.
"""

import contextlib
import multiprocessing
import os
import signal
import traceback
from dataclasses import dataclass, replace

import numpy as np

from assist.mpc_controller import ProblemLibrary
from drivermodel.chain import MarkovChain
from drivermodel.profile import ProfileError, load_profile
from drivermodel.synthetic import PerfectDriver
from sim.messages import Advice, Observation
from study.episodes import build_controllers
from study.errors import InputError, interrupts_kept_from_children
from study.scenario import Scenario, controller_model, load_scenario, with_overrides

CONTROLLER_OF = {"passive": "passive", "personalised": "smpc", "paper-smpc": "smpc"}
PAPER_PROFILES = ("paper-scenario-1", "paper-scenario-2")
"""The paper's chain (its Q, Eq. 8) on the bins W of each of its two scenarios."""


WARMED_DELAY_STEPS = 4
"""The longest delay (control steps) whose marker problems are built before a block: the
learner's longest (``drivermodel.personal.PersonalDriverModel``'s ``max_delay_steps``, 2 s)."""


class PlannerError(RuntimeError):
    """The planner process failed; the message is the failure's last line inside it."""


@dataclass(frozen=True)
class PlannerSpec:
    """What a planner process builds.

    Attributes
    ----------
    scenario : str
        Scenario name or file (vehicle, weights, tree).
    condition : str
        ``passive``, ``personalised`` or ``paper-smpc``.
    model_profile : str
        The population profile: the personalised SMPC starts from it; the ``paper-smpc``
        plans with the paper's chain on its bins (:func:`planning_profile`).
    seed : int
        Seeds the SMPC's tree sampling.
    settings : tuple of str
        Scenario overrides for the planner (``key=value``).
    driver_response : bool
        The block may plan through the participant's identified response (a personalised
        block with the followable advice): its problems are built before the block too.
    """

    scenario: str
    condition: str
    model_profile: str
    seed: int
    settings: tuple[str, ...] = ()
    driver_response: bool = False


def planning_profile(condition: str, population_profile: str) -> str:
    """The profile a condition plans with.

    ``paper-smpc`` plans with the paper's chain, on the bins in which the session measures
    errors (the population profile's): the shipped paper profile with those bins.
    ``passive`` and ``personalised`` plan with the population profile (the personalised
    SMPC then replaces its chain by the participant's estimate, step by step).

    Raises
    ------
    InputError
        The population profile cannot be read, or (for ``paper-smpc``) its bins are none
        of the paper's.
    """
    if condition != "paper-smpc":
        return population_profile
    try:
        bins = load_profile(population_profile).bins
        for name in PAPER_PROFILES:
            paper = load_profile(name).bins
            if paper.size == bins.size and np.allclose(paper.values_mps2, bins.values_mps2):
                return name
    except ProfileError as exc:
        raise InputError(str(exc)) from None
    raise InputError(f"population_profile {population_profile}: its bins {bins.values_mps2.tolist()} are none of "
                     f"the paper's ({', '.join(PAPER_PROFILES)}), so paper-smpc cannot plan with the paper's chain")


def planner_scenario(spec: PlannerSpec):
    """The one-vehicle scenario the planner of a lab condition plans with (raises InputError)."""
    scenario = load_scenario(spec.scenario, spec.settings)
    scenario = replace(scenario, controller=replace(scenario.controller,
                                                    profile=planning_profile(spec.condition, spec.model_profile)))
    return with_overrides(scenario, controller=CONTROLLER_OF[spec.condition], vehicles=1)


@dataclass(frozen=True)
class PlanningSetup:
    """A condition's planner as read once, before the session's first block: the
    one-vehicle scenario it plans with and the driver model of its profile. Building a
    controller from it reads no file (a running session reads none).

    Attributes
    ----------
    scenario : Scenario
        :func:`planner_scenario` of the spec.
    model : tuple
        The (bins, chain) of its profile (:func:`study.scenario.controller_model`).
    seed : int
        Seeds the SMPC's tree sampling (the block's).
    driver_response : bool
        As :class:`PlannerSpec`'s.
    """

    scenario: Scenario
    model: tuple
    seed: int
    driver_response: bool = False


def set_up_planning(spec: PlannerSpec) -> PlanningSetup:
    """Read a condition's planner: its scenario and profile (raises InputError)."""
    scenario = planner_scenario(spec)
    return PlanningSetup(scenario, controller_model(scenario), spec.seed, spec.driver_response)


def build_controller(setup: PlanningSetup):
    """The one-vehicle MPC controller of a lab condition (built inside the planner process)."""
    return build_controllers(setup.scenario, [PerfectDriver()], setup.seed, setup.model)[0]


def warm_up(controller, observation: Observation, with_response: bool = False) -> None:
    """Build (and compile) every problem capacity the condition can need, and the solvers that
    rescue a stalled solve, before the block starts; with ``with_response`` also the problems
    that plan through a driver's lag and gain (docs/design.md §11.3), which the personalised
    SMPC needs from the moment the learner's gate hands it the participant's model.

    A plan of markers (``MpcConfig.marker_tracking_s``) has a problem per delay: those of
    delays up to :data:`WARMED_DELAY_STEPS` are built too when it may plan through a response.

    The controller solves once (from ``observation``): use a throwaway controller, since the
    advice it gives counts as given (a delayed driver's committed controls)."""
    config = controller.config
    largest = controller.error_model.scenarios(0, controller.bins.zero_bin, config.horizon_steps).size
    delays = range(WARMED_DELAY_STEPS + 1) if with_response and config.marker_tracking_s else (0,)
    for capacity in config.capacities:
        for solver in (config.solver, "sqp-rescue", "ipopt-backup") if config.solver == "sqp" else (config.solver,):
            for variant in (False, True) if with_response else (False,):
                for delay in delays:
                    ProblemLibrary.get(controller.vehicle, controller.fuel, config, controller.step_s, capacity,
                                       solver, with_response=variant, delay_steps=delay)
        if capacity >= largest:
            break
    controller.advise(observation)
    controller.forget_plan()


class DriverModelInUse:
    """Which driver model a block's controller plans with: the block's configured one
    (the population's bins and chain, or the paper's) or the learner's latest.

    Parameters
    ----------
    controller : MpcController
        Just built for the block; its bins and chain are the configured model.
    """

    def __init__(self, controller):
        self.controller = controller
        self.configured = (controller.bins, getattr(controller.error_model, "chain", None))
        self.learned = False

    def use(self, model) -> None:
        """Plan the next step with ``model`` (a ``PlanningModel``), or, for ``None``, with the
        configured model (restored if the learner's was in use)."""
        if model is not None:
            self.controller.use_driver_model(model.bins, MarkovChain(np.asarray(model.transition)))
            self.learned = True
        elif self.learned:
            self.controller.use_driver_model(*self.configured)
            self.learned = False


class Planning:
    """A session's planning, wherever it runs: a block's controller and the driver model it plans with.

    ``configure`` builds a block's controller, planning with ``model`` from the start when
    one is given, and with ``warm`` first builds every problem it may need
    (:func:`warm_up`); ``plan`` advises, with ``model`` as :meth:`DriverModelInUse.use`
    takes it.
    """

    def __init__(self):
        self.controller = self.in_use = None

    def configure(self, setup: PlanningSetup, first: Observation, model, warm: bool) -> None:
        if warm:
            throwaway = build_controller(setup)
            DriverModelInUse(throwaway).use(model)
            warm_up(throwaway, first, with_response=setup.driver_response)
        self.controller = build_controller(setup)  # it has given no advice yet (the warm-up's is not)
        self.in_use = DriverModelInUse(self.controller)
        self.in_use.use(model)

    def plan(self, observation: Observation, model) -> Advice:
        self.in_use.use(model)
        return self.controller.advise(observation)


def _failure_line(exc: Exception) -> str:
    """A failure inside the planner as one line (its traceback too with ``DRIVERLOOP_DEBUG``)."""
    if os.environ.get("DRIVERLOOP_DEBUG"):
        traceback.print_exc()
    return traceback.format_exception_only(type(exc), exc)[-1].strip()


PLANNER_NICENESS = 5
"""How much lower the planner process's scheduling priority is than the session's: on a
machine of two cores the HUD's frame loop keeps its core when the planner works hard."""
MATHS_THREADS = ("OPENBLAS_NUM_THREADS", "OMP_NUM_THREADS", "MKL_NUM_THREADS")
"""The variables that give a numerical library its threads: one, in the planner process."""


@contextlib.contextmanager
def _single_threaded_maths():
    """Start a child inside this block with one thread for its BLAS and OpenMP (unless the
    environment sets them): the planner's problems are small, and a second thread would
    take the core the HUD draws on."""
    added = [name for name in MATHS_THREADS if name not in os.environ]
    os.environ.update({name: "1" for name in added})
    try:
        yield
    finally:
        for name in added:
            os.environ.pop(name, None)


def _serve(connection) -> None:
    """The planner process: ``("configure", setup, (first, model, warm))`` and
    ``("plan", observation, model)`` messages, answered as :class:`Planning` does.

    Ctrl-C is the session's to handle, so it is ignored here; a failure is sent back as
    ``("error", line)``; the session's end (a closed or broken pipe) ends the process quietly.
    """
    signal.signal(signal.SIGINT, signal.SIG_IGN)
    with contextlib.suppress(OSError):  # below the HUD's frame loop when both want a core (docs/design.md §13.1)
        os.nice(PLANNER_NICENESS)
    planning = Planning()
    try:
        while True:
            message = connection.recv()
            if message is None:
                return
            kind, payload, extra = message
            try:
                if kind == "configure":
                    planning.configure(payload, *extra)
                    answer = "ready"
                else:
                    answer = planning.plan(payload, extra)
            except Exception as exc:
                answer = ("error", _failure_line(exc))
            connection.send(answer)
    except (EOFError, ConnectionResetError, BrokenPipeError):
        return  # the session is gone


class PlannerProcess:
    """A planner process for a whole session: :meth:`configure` it for each block, then
    :meth:`submit` observations and :meth:`poll` or :meth:`wait` for the advice.

    Problems built (and compiled) for one block are kept for the next. A failure inside
    the process is raised here as :class:`PlannerError`.
    """

    def __init__(self):
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child,), daemon=True)
        with interrupts_kept_from_children(), _single_threaded_maths():  # a Ctrl-C to the group is the session's
            self._process.start()
        child.close()
        self.pending, self._asked_step, self.answered_step = False, None, None

    @property
    def pid(self) -> int:
        return self._process.pid

    def configure(self, setup: PlanningSetup, first: Observation, timeout_s: float = 600.0, model=None,
                  warm: bool = True) -> None:
        """Build the block's controller (and its problems, from ``first``) and wait until it is ready.

        Parameters
        ----------
        setup : PlanningSetup
        first : Observation
            The block's first state, for the warm-up solve.
        timeout_s : float
        model : PlanningModel or None
            The driver model to plan with from the start (the participant's bins, chain
            and response); ``None``: the setup's.
        warm : bool
            Build every problem the block may need before it starts, so that no solve of a
            real-time session waits for one to be built (:func:`warm_up`). A session with
            no deadline (headless, not paced in real time: it waits for every solve) skips
            it: its problems are built as they are first needed, and the advice is the same.
        """
        self._connection.send(("configure", setup, (first, model, warm)))
        if not self._connection.poll(timeout_s):
            raise PlannerError(f"the planner did not get ready within {timeout_s:g} s")
        if self._receive() != "ready":
            raise PlannerError("the planner answered out of turn")
        self.pending = False

    def submit(self, observation: Observation, model=None) -> None:
        """Ask for the advice of ``observation.step`` (one request at a time).

        Parameters
        ----------
        observation : Observation
            With ``model``, its ``response`` is the model's and its ``last_error_mps2``
            the residual against it.
        model : PlanningModel or None
            Plan with the learner's bins and chain (``use_driver_model``); ``None`` plans
            with the block's configured model.
        """
        self._connection.send(("plan", observation, model))
        self.pending, self._asked_step = True, observation.step

    def poll(self) -> Advice | None:
        """The answer, if it has arrived; :attr:`answered_step` says which step it is for."""
        return self.wait(0.0)

    def wait(self, timeout_s: float | None = None) -> Advice | None:
        """Block until the answer arrives (or ``timeout_s`` passes)."""
        if self.pending and self._connection.poll(timeout_s):
            self.pending, self.answered_step = False, self._asked_step
            return self._receive()
        return None

    def _receive(self):
        try:
            answer = self._connection.recv()
        except (EOFError, ConnectionResetError):
            raise PlannerError(f"the planner process ended unexpectedly (exit code {self._process.exitcode})") \
                from None
        if isinstance(answer, tuple) and len(answer) == 2 and answer[0] == "error":
            raise PlannerError(f"the planner failed: {answer[1]}")
        return answer

    def finish_block(self) -> None:
        """Collect any answer still on its way, so the next block starts clean."""
        if self.pending and self._connection.poll(30.0):
            self._receive()
        self.pending = False

    def close(self) -> None:
        """End the process: ask it to stop, and terminate it if it does not within 5 s
        (it may be in the middle of a solve or a compilation)."""
        try:
            self._connection.send(None)
        except (BrokenPipeError, EOFError, OSError):
            pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
            self._process.join(timeout=5.0)
        self._connection.close()


class InlinePlanner:
    """The planner of a session with no real-time deadline, in the session's own process.

    A headless session that is not paced in real time waits for every answer, so a
    planner process would only add its start-up and a round trip per step; this one has
    :class:`PlannerProcess`'s interface and solves at :meth:`submit`, with the same
    controllers and so the same advice (docs/design.md §13.1). A failure is raised as
    :class:`PlannerError`, as the process's is.
    """

    def __init__(self):
        self._planning = Planning()
        self._answer = None
        self.pending, self._asked_step, self.answered_step = False, None, None

    def configure(self, setup: PlanningSetup, first: Observation, timeout_s: float = 600.0, model=None,
                  warm: bool = True) -> None:
        """As :meth:`PlannerProcess.configure` (``timeout_s`` is not needed: it returns when built)."""
        self._call(self._planning.configure, setup, first, model, warm)
        self.pending = False

    def submit(self, observation: Observation, model=None) -> None:
        """Solve for ``observation.step`` now; :meth:`wait` hands the advice over."""
        self._answer = self._call(self._planning.plan, observation, model)
        self.pending, self._asked_step = True, observation.step

    def poll(self) -> Advice | None:
        return self.wait()

    def wait(self, timeout_s: float | None = None) -> Advice | None:
        if not self.pending:
            return None
        self.pending, self.answered_step = False, self._asked_step
        return self._answer

    def finish_block(self) -> None:
        self.pending = False

    def close(self) -> None:
        pass

    @staticmethod
    def _call(function, *args):
        try:
            return function(*args)
        except Exception as exc:  # as the planner process reports it
            raise PlannerError(f"the planner failed: {_failure_line(exc)}") from None
