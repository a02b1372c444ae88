"""Solvers for :class:`assist.mpc_problem.MpcProblem`.

* :class:`IpoptSolver` is the reference: IPOPT on the expanded NLP.
* :class:`SqpSolver` is the fast path: CasADi's ``sqpmethod`` with the exact Hessian
  (eigenvalue-clipped to be convex), the dense QP solver ``daqp``, and a monotone line
  search long enough to cross the smoothed zeta kink (CasADi's default of 3 backtracks
  makes it cycle there). Large scenario capacities use the mapped NLP, compiled to C
  with CasADi's JIT when a C compiler is available. Optionally it continues in the zeta
  smoothing width: the kink makes the problem multi-modal (each control either coasts
  at the kink or drives), and a smooth problem solved first leads to a better basin
  than the warm start's.

Both report the solver status, iterations and wall time.
"""

import os
import shutil
import tempfile
import time
from contextlib import contextmanager
from dataclasses import dataclass
from pathlib import Path

import casadi as ca
import numpy as np

from assist.mpc_problem import MpcProblem

SOLVER_NAMES = ("sqp", "ipopt")
COMPILE_FROM_CAPACITY = 8
"""Capacities from this size up are compiled (when a C compiler is found)."""


@dataclass(frozen=True, eq=False)
class SolveResult:
    """Outcome of one solve: the advised sequence u and how it was found."""

    controls_mps2: np.ndarray
    objective: float
    success: bool
    iterations: int
    status: str
    solve_ms: float


class IpoptSolver:
    """IPOPT on the expanded NLP (the reference optimum).

    Parameters
    ----------
    problem : MpcProblem
    tol : float
        IPOPT's convergence tolerance.
    warm_start : bool
        Use IPOPT's warm-start settings (a small initial barrier parameter) instead of
        only taking the start as a guess.
    """

    name = "ipopt"

    def __init__(self, problem: MpcProblem, tol: float = 1e-8, warm_start: bool = False, max_iter: int = 300):
        self.problem = problem
        options = {"ipopt.print_level": 0, "ipopt.sb": "yes", "print_time": 0, "ipopt.tol": tol,
                   "ipopt.max_iter": max_iter, "error_on_fail": False}
        if warm_start:
            options.update({"ipopt.warm_start_init_point": "yes", "ipopt.mu_init": 1e-4,
                            "ipopt.warm_start_bound_push": 1e-8, "ipopt.warm_start_mult_bound_push": 1e-8})
        self._solver = ca.nlpsol("mpc_ipopt", "ipopt", problem.nlp(), options)
        self._v_max = problem.vehicle.v_max_mps

    def solve(self, params: np.ndarray, lower: np.ndarray, upper: np.ndarray, start: np.ndarray) -> SolveResult:
        t0 = time.perf_counter()
        out = self._solver(x0=np.clip(start, lower, upper), p=params, lbx=lower, ubx=upper,
                           lbg=-np.inf, ubg=self._v_max)
        stats = self._solver.stats()
        status = stats.get("return_status", "unknown")
        ok = bool(stats.get("success")) or status == "Solved_To_Acceptable_Level"
        return SolveResult(np.asarray(out["x"]).ravel(), float(out["f"]), ok, int(stats.get("iter_count", 0)),
                           status, (time.perf_counter() - t0) * 1e3)


class SqpSolver:
    """CasADi ``sqpmethod`` with ``daqp``, tuned for this problem.

    Parameters
    ----------
    problem : MpcProblem
    continuation : tuple of float
        Wider zeta widths (m/s^2) solved first, each warm-starting the next; the last
        solve uses the problem's own width. Empty: a single solve.
    compile : bool or None
        Compile the mapped NLP to C; ``None`` decides by capacity and compiler.
    tol : float
        Dual infeasibility at which it stops.
    """

    name = "sqp"

    def __init__(self, problem: MpcProblem, continuation: tuple[float, ...] = (), compile: bool | None = None,
                 tol: float = 1e-6, max_iter: int = 60):
        self.problem, self.continuation = problem, continuation
        if compile is None:
            compile = problem.capacity >= COMPILE_FROM_CAPACITY and c_compiler() is not None
        options = {"qpsol": "daqp", "qpsol_options": {"error_on_fail": False},
                   "hessian_approximation": "exact", "convexify_strategy": "eigen-clip", "convexify_margin": 1e-8,
                   "max_iter": max_iter, "max_iter_ls": 25, "merit_memory": 1, "tol_du": tol, "tol_pr": 1e-8,
                   "min_step_size": 1e-14, "print_header": False, "print_iteration": False, "print_status": False,
                   "print_time": False, "error_on_fail": False}
        self.compiled = False
        if compile:
            try:
                with in_jit_folder():
                    self._solver = ca.nlpsol("mpc_sqp", "sqpmethod", problem.nlp(mapped=True),
                                             {**options, **jit_options()})
                self.compiled = True
            except RuntimeError:  # no working compiler after all: evaluate in CasADi's virtual machine
                compile = False
        if not compile:
            self._solver = ca.nlpsol("mpc_sqp", "sqpmethod", problem.nlp(), options)
        self._v_max = problem.vehicle.v_max_mps

    def solve(self, params: np.ndarray, lower: np.ndarray, upper: np.ndarray, start: np.ndarray) -> SolveResult:
        t0 = time.perf_counter()
        u = np.clip(np.asarray(start, dtype=float), lower, upper)
        target = params[MpcProblem.SIGMA]
        iterations = 0
        for sigma in [s for s in self.continuation if s > target] + [target]:
            staged = params.copy()
            staged[MpcProblem.SIGMA] = sigma
            out = self._solver(x0=u, p=staged, lbx=lower, ubx=upper, lbg=-np.inf, ubg=self._v_max)
            u = np.clip(np.asarray(out["x"]).ravel(), lower, upper)
            ok, status, used = self._outcome()
            iterations += used
        speeds = np.asarray(out["g"]).ravel()
        ok = ok and bool(np.all(speeds <= self._v_max + 1e-4)) and bool(np.all(np.isfinite(u)))
        return SolveResult(u, float(out["f"]), ok, iterations, status, (time.perf_counter() - t0) * 1e3)

    def _outcome(self) -> tuple[bool, str, int]:
        """(converged, status, iterations) of the last call.

        CasADi's ``success`` flag is sometimes false beside ``Solve_Succeeded``, so the
        status decides. A search direction too small to move is a point the line search
        cannot improve: accepted, as its feasibility is checked by the caller.
        """
        try:
            stats = self._solver.stats()
        except RuntimeError:  # CasADi cannot name some statuses; treat them as failures
            return False, "unknown", 0
        status = str(stats.get("return_status"))
        ok = bool(stats.get("success")) or status in ("Solve_Succeeded", "Search_Direction_Becomes_Too_Small")
        return ok, status, int(stats.get("iter_count", 0))


def c_compiler() -> str | None:
    """A C compiler for CasADi's JIT, if one is on the PATH."""
    return shutil.which("gcc") or shutil.which("cc")


def jit_options() -> dict:
    """Options that compile a CasADi function to C (see :func:`in_jit_folder`)."""
    return {"jit": True, "compiler": "shell", "jit_cleanup": True,
            "jit_options": {"flags": ["-O1"], "compiler": c_compiler()}}


@contextmanager
def in_jit_folder():
    """Work in the private JIT folder: CasADi writes its generated C source to the working directory."""
    folder = Path(tempfile.gettempdir()) / "driverloop-jit"
    folder.mkdir(exist_ok=True)
    previous = os.getcwd()
    os.chdir(folder)
    try:
        yield
    finally:
        os.chdir(previous)


def make_solver(name: str, problem: MpcProblem, **options):
    """A solver by name: ``sqp`` (the fast path) or ``ipopt`` (the reference)."""
    if name == "sqp":
        return SqpSolver(problem, **options)
    if name == "ipopt":
        return IpoptSolver(problem, **options)
    raise ValueError(f"unknown solver {name!r}")
