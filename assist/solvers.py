"""Solvers for :class:`assist.mpc_problem.MpcProblem`.

* :class:`IpoptSolver` is the reference: IPOPT on the expanded NLP.
* :class:`SqpSolver` is the fast path: CasADi's ``sqpmethod`` with the exact Hessian
  (eigenvalue-clipped to be convex), the dense QP solver ``daqp``, and a monotone line
  search long enough to cross the smoothed zeta kink (CasADi's default of 3 backtracks
  makes it cycle there). Its derivatives are built per scenario and summed
  (:meth:`MpcProblem.derivatives`), 2-3 times cheaper than CasADi's own of the summed
  cost. Large scenario capacities use the mapped NLP and derivatives, compiled to C with
  CasADi's JIT when a C compiler is available. Optionally it continues in the zeta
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

from assist.buffered import BufferedFunction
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
    """Solver iterations, or -1 where the solver does not report them."""
    status: str
    solve_ms: float
    speeds_mps: np.ndarray | None = None
    """Every scenario's planned speeds after each step, shape (capacity, M), from the optimiser's model."""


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

    def solve(self, params: np.ndarray, lower: np.ndarray, upper: np.ndarray, start: np.ndarray,
              speed_limits: np.ndarray | None = None) -> SolveResult:
        t0 = time.perf_counter()
        out = self._solver(x0=np.clip(start, lower, upper), p=params, lbx=lower, ubx=upper,
                           lbg=-np.inf, ubg=self.problem.speed_limits() if speed_limits is None else speed_limits)
        stats = self._solver.stats()
        status = stats.get("return_status", "unknown")
        ok = bool(stats.get("success")) or status == "Solved_To_Acceptable_Level"
        return SolveResult(np.asarray(out["x"]).ravel(), float(out["f"]), ok, int(stats.get("iter_count", 0)),
                           status, (time.perf_counter() - t0) * 1e3,
                           np.asarray(out["g"]).reshape(self.problem.capacity, self.problem.horizon))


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
    kkt_tol : float
        Largest stationarity residual accepted as converged (see :meth:`_converged`).
    """

    name = "sqp"

    def __init__(self, problem: MpcProblem, continuation: tuple[float, ...] = (), compile: bool | None = None,
                 tol: float = 1e-6, max_iter: int = 60, kkt_tol: float = 1e-4):
        self.problem, self.continuation, self.kkt_tol = problem, continuation, kkt_tol
        nlp = problem.nlp()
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
                    derivatives = problem.derivatives(mapped=True, options=jit_options())
                    self._solver = ca.nlpsol("mpc_sqp", "sqpmethod", problem.nlp(mapped=True),
                                             {**options, **derivatives, **jit_options()})
                self.compiled = True
            except RuntimeError:  # no working compiler after all: evaluate in CasADi's virtual machine
                compile = False
        if not compile:
            derivatives = problem.derivatives()
            self._solver = ca.nlpsol("mpc_sqp", "sqpmethod", nlp, {**options, **derivatives})
        self._call = BufferedFunction(self._solver)
        self._call.inputs["lbg"][:] = -np.inf
        x, p = ca.MX.sym("x", problem.horizon), ca.MX.sym("p", problem.n_params)
        _, grad, _, jac = derivatives["jac_fg"](x, p)
        self._gradients = BufferedFunction(ca.Function("mpc_gradients", [x, p], [grad, ca.densify(jac)],
                                                       ["x", "p"], ["grad", "jac"]))

    def solve(self, params: np.ndarray, lower: np.ndarray, upper: np.ndarray, start: np.ndarray,
              speed_limits: np.ndarray | None = None) -> SolveResult:
        t0 = time.perf_counter()
        limits = self.problem.speed_limits() if speed_limits is None else speed_limits
        u = np.clip(np.asarray(start, dtype=float), lower, upper)
        target = params[MpcProblem.SIGMA]
        call = self._call
        call.inputs["lam_x0"][:] = call.inputs["lam_g0"][:] = 0.0
        for sigma in [s for s in self.continuation if s > target] + [target]:
            staged = params.copy()
            staged[MpcProblem.SIGMA] = sigma
            out = call(x0=u, p=staged, lbx=lower, ubx=upper, ubg=limits)
            u = np.clip(out["x"], lower, upper)
        ok, status = self._converged(out, params, lower, upper, limits)
        return SolveResult(u.copy(), float(out["f"][0]), ok, -1, status, (time.perf_counter() - t0) * 1e3,
                           out["g"].reshape(self.problem.capacity, self.problem.horizon).copy())

    def _converged(self, out, params, lower, upper, limits) -> tuple[bool, str]:
        """Whether the answer is a KKT point, judged from the answer alone.

        CasADi's sqpmethod status is unreliable here: its ``stats()`` raises for some
        outcomes and otherwise may report a status left over from an earlier solve, which
        made results depend on what a process had solved before. So feasibility and
        stationarity, ``grad f + J' lam_g + lam_x = 0``, are checked directly. Controls
        fixed by equal bounds are set by clipping, so only the free ones are checked
        against their bounds.
        """
        x, lam_g, lam_x = out["x"], out["lam_g"], out["lam_x"]
        if not (np.all(np.isfinite(x)) and np.all(np.isfinite(lam_g)) and np.all(np.isfinite(lam_x))):
            return False, "not finite"
        free = lower < upper
        if np.any(x[free] < lower[free] - 1e-8) or np.any(x[free] > upper[free] + 1e-8):
            return False, "outside the bounds"
        if np.any(out["g"].ravel() > limits + 1e-4):
            return False, "speed limit violated"
        gradients = self._gradients(x=x, p=params)
        jac = gradients["jac"].reshape(self.problem.capacity * self.problem.horizon, -1, order="F")
        residual = np.abs(gradients["grad"] + jac.T @ lam_g + lam_x).max()
        if residual > self.kkt_tol:
            return False, f"not stationary ({residual:.1e})"
        return True, "converged"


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
