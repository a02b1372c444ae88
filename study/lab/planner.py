"""The MPC of a lab session, solving in its own process so it never stalls the HUD.

CasADi holds Python's GIL while it solves, so a thread would still stall rendering; a
separate process does not. The session sends, during control step k, an observation of
the state predicted for step k + 1 (and, when personalising, the current Q-hat); the
planner answers with the advice. The HUD polls the answer; if it is not there when step
k + 1 begins, the session uses the shifted previous plan and logs a late solve.
"""

import multiprocessing
from dataclasses import dataclass, replace

import numpy as np

from assist.mpc_controller import ProblemLibrary
from drivermodel.chain import MarkovChain
from drivermodel.synthetic import PerfectDriver
from sim.messages import Advice, Observation
from study.episodes import build_controllers
from study.scenario import load_scenario, with_overrides

CONTROLLER_OF = {"passive": "passive", "personalised": "smpc", "paper-smpc": "smpc"}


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
        The driver model the SMPC starts from (the population profile).
    seed : int
        Seeds the SMPC's tree sampling.
    settings : tuple of str
        Scenario overrides for the planner (``key=value``).
    """

    scenario: str
    condition: str
    model_profile: str
    seed: int
    settings: tuple[str, ...] = ()


def build_controller(spec: PlannerSpec):
    """The one-vehicle MPC controller of a lab condition (built inside the planner process)."""
    scenario = with_overrides(load_scenario(spec.scenario, spec.settings), controller=CONTROLLER_OF[spec.condition],
                              vehicles=1)
    scenario = replace(scenario, controller=replace(scenario.controller, profile=spec.model_profile))
    return build_controllers(scenario, [PerfectDriver()], spec.seed)[0]


def warm_up(controller, observation: Observation) -> None:
    """Build (and compile) every problem capacity the condition can need, and the solvers that
    rescue a stalled solve, before the block starts."""
    config = controller.config
    largest = controller.error_model.scenarios(0, controller.bins.zero_bin, config.horizon_steps).size
    for capacity in config.capacities:
        for solver in (config.solver, "sqp-rescue", "ipopt-backup") if config.solver == "sqp" else (config.solver,):
            ProblemLibrary.get(controller.vehicle, controller.fuel, config, controller.step_s, capacity, solver)
        if capacity >= largest:
            break
    controller.advise(observation)
    controller.forget_plan()  # the warm-up solve must not warm-start the block


def _serve(connection) -> None:
    """The planner process: ``configure`` builds a block's controller, ``plan`` advises."""
    controller = None
    while True:
        message = connection.recv()
        if message is None:
            return
        kind, payload, extra = message
        if kind == "configure":
            controller = build_controller(payload)
            warm_up(controller, extra)
            connection.send("ready")
            continue
        if extra is not None and hasattr(controller.error_model, "update_chain"):
            controller.error_model.update_chain(MarkovChain(np.asarray(extra)))
        connection.send(controller.advise(payload))


class PlannerProcess:
    """A planner process for a whole session: :meth:`configure` it for each block, then
    :meth:`submit` observations and :meth:`poll` or :meth:`wait` for the advice.

    Problems built (and compiled) for one block are kept for the next.
    """

    def __init__(self):
        context = multiprocessing.get_context("spawn")
        self._connection, child = context.Pipe()
        self._process = context.Process(target=_serve, args=(child,), daemon=True)
        self._process.start()
        self.pending, self._asked_step, self.answered_step = False, None, None

    def configure(self, spec: PlannerSpec, first: Observation, timeout_s: float = 600.0) -> None:
        """Build the block's controller (and its problems, from ``first``) and wait until it is ready."""
        self._connection.send(("configure", spec, first))
        if not (self._connection.poll(timeout_s) and self._connection.recv() == "ready"):
            raise RuntimeError("the planner did not get ready")
        self.pending = False

    def submit(self, observation: Observation, transition: np.ndarray | None = None) -> None:
        """Ask for the advice of ``observation.step`` (one request at a time)."""
        self._connection.send(("plan", observation, transition))
        self.pending, self._asked_step = True, observation.step

    def poll(self) -> Advice | None:
        """The answer, if it has arrived; :attr:`answered_step` says which step it is for."""
        return self.wait(0.0)

    def wait(self, timeout_s: float | None = None) -> Advice | None:
        """Block until the answer arrives (or ``timeout_s`` passes)."""
        if self.pending and self._connection.poll(timeout_s):
            self.pending, self.answered_step = False, self._asked_step
            return self._connection.recv()
        return None

    def finish_block(self) -> None:
        """Collect any answer still on its way, so the next block starts clean."""
        if self.pending and self._connection.poll(30.0):
            self._connection.recv()
        self.pending = False

    def close(self) -> None:
        try:
            self.finish_block()
            self._connection.send(None)
        except (BrokenPipeError, EOFError, OSError):
            pass
        self._process.join(timeout=5.0)
        if self._process.is_alive():
            self._process.terminate()
