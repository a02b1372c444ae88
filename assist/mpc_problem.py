"""The scenario MPC problem of Eq. 3 and Eq. 7, built once in CasADi.

One advised control sequence u(k..k+M-1) is shared by every scenario, as in the paper.
Scenario l applies the driver's response to it (docs/design.md §11.3),
``u^f_j = g y_j + omega_l(j)`` with the lagged advice ``y_j = a y_{j-1} + (1 - a) u_j``
(the x of ``sim.messages.DriverResponse``, y_{-1} given), the participant's lag factor a
and gain g, and the residual omega_l of the error model. a = 0 and g = 1 are the paper's
u^f = u + omega, built without the response's terms (``with_response=False``) so that its
numbers stay exactly as they were. u^f is rolled out with the model of ``sim`` (Eq. 1,
Eq. 2) under smoothed ops. The cost is the probability-weighted sum over scenarios of, at
each step j = 0..M-1 (state x_j before and x_{j+1} after the step's control):

* ``c1 fuel(v_j, u^f_j) / (v_j + 1 m/s)``: fuel per metre (the +1 m/s guards v = 0),
  with fuel by Eq. 2 or, with ``fuel_model``, by the smooth fit of a SUMO model
  (:mod:`sim.fuel_fit`, docs/design.md §3.10);
* ``c2(gap) max(0, R)^2`` with ``R = S0 + t_hd (v_i - v_j) + (s_i - s_j)`` of Eq. 3 at
  x_{j+1}, ``c2(gap) = c2 (1 - tanh((gap - S0) / (2 * gap_scale)))``, which is
  ``2 c2 / (1 + exp((gap - S0) / gap_scale))`` written without overflow;
* ``c3 (v_{j+1} - v_target)^2``;
* ``c4 / (1 + alpha j) (u^f_j)^2``, the discounted effort of Eq. 7 (alpha = 0 gives Eq. 3);
* ``w_stop max(0, s_{j+1} - (line - margin))^2`` on steps before the planned green;
* ``c5 (u_j - u_{j-1})^2``, the change of the advice, with u_{-1} the advice last given
  (docs/design.md §11.5; c5 = 0, the default, leaves it out, so the cost is the paper's).
  It is the same in every scenario. Its terms between committed controls are constants,
  so it penalises the changes of the free controls (the first from the advice last given).
* ``w_h max(0, d0 + h v_{j+1} - (s_lead(j+1) - s_{j+1} - L))^2``, the time gap h to the
  predicted car ahead (bumper to bumper, L the car's length) in every scenario at every
  step (docs/design.md §8.1; h = 0, the default, leaves it out, so the cost is the paper's).

Speeds stay in [v_min, v_max] in every scenario: v >= 0 by the (smoothed) floor of Eq. 1
and ``v <= v_max`` as constraints. Bounds on u^f in every scenario are box bounds on u,
passed at solve time (:meth:`MpcProblem.control_bounds`). Parameters are packed into one
vector (:meth:`MpcProblem.pack`), so the NLP is built once per scenario capacity and
reused for every solve.

The controls u_j are those the driver acts on at step j. For a driver d steps late the
first d of them are advice already given, fixed by equal bounds (``committed_mps2``).

**The drawn speed as the decision** (``tracking_s`` > 0; docs/design.md §11.7). A HUD
participant does not apply an acceleration: they track the drawn marker. The problem's
decisions after the d committed controls are then the markers m_j, the speeds the HUD
draws, and the participant's command is that of a proportional tracker of what they saw
d steps before, in each scenario from its own speed:
``u_j = resistance(v_{j-d}) + (m_j - v_{j-d}) / tracking_s``, rolled out through the
response's lag and gain as above. The tracker's feedback is inside the tree: a scenario
whose errors slow the car is corrected by the participant, as it is in the car. With one
scenario, no errors, d = 0, a = 0, g = 1 and ``tracking_s`` = Delta t the tracker is
dead-beat (``v_{j+1} = m_j``), a change of variables of the paper's problem. Speeds above
v_max are priced, not forbidden, so that every marker sequence within [0, v_max] (the
passive advice among them) is feasible under any response; the marker's content above
:data:`MARKER_CORNER_HZ` is priced by c5 (a first-order high-pass of the markers from the
one last drawn), in place of the change of the acceleration.
"""

from dataclasses import dataclass, field, replace

import casadi as ca
import numpy as np

from assist.smoothing import SmoothOps, smooth_positive
from sim.fuel import braked_fuel_rate_mlps, fuel_rate_mlps
from sim.fuel_fit import objective_rate_mlps
from sim.params import FuelParams, VehicleParams
from sim.validation import require, require_non_negative, require_positive
from sim.vehicle import resistance_mps2, step as vehicle_step

MARKER_CORNER_HZ = 0.15
"""Corner of the high-pass whose output c5 prices in the marker formulation: below about
0.15 Hz people invert the car's dynamics from a preview (Yamagami & Burden 2019), above
it a moving marker is chased, not followed."""
SATURATION_BLEND_MPS2 = 0.1
"""The marker formulation's clip of u^f at the vehicle's limits is rounded this far either side
of each limit (:func:`_rounded_clip`): a tracker's command saturates often, and at the exact
clip's kink the fast solver stalled and IPOPT took up to 2 s a solve."""
SPEED_LIMIT_WEIGHT = 100.0
"""The marker formulation's price of a speed above v_max (per (m/s)^2), in place of the
hard limit, so that any drawn marker sequence within [0, v_max] is feasible."""


@dataclass(frozen=True)
class MpcWeights:
    """Weights and shapes of the MPC cost; the paper omits them (docs/design.md §3.5 gives these).

    Attributes
    ----------
    fuel_per_m : float
        c1, on fuel per metre in ml/m.
    gap : float
        c2, on the squared gap violation R (m^2).
    speed : float
        c3, on the squared deviation from the target speed ((m/s)^2).
    control : float
        c4, on the squared applied control ((m/s^2)^2).
    standstill_gap_m, time_headway_s : float
        S0 and t_hd of R (Eq. 3).
    gap_scale_m : float
        How fast c2(gap) fades as the gap grows beyond S0.
    stop_line_weight : float
        Weight of the soft stop-line term.
    stop_line_margin_m : float
        The plan stops this far before the line while it is red.
    advice_change : float
        c5, on the squared change of the advice from step to step, (u_j - u_{j-1})^2 with
        u_{-1} the advice last given ((m/s^2)^2; docs/design.md §11.5). Followable advice
        does not jump; 0, the default, keeps the paper's cost.
    time_gap_s : float
        h, the time gap to the car ahead that every scenario keeps at every step of the
        horizon: ``gap_{j+1} >= time_gap_margin_m + h v_{j+1}`` on the bumper-to-bumper
        gap to the predicted lead, held softly by ``time_gap_weight`` on the squared
        shortfall (a slack priced heavily, eliminated; docs/design.md §8.1). 0, the
        default, leaves it out: the paper's problem, whose R keeps the gap only at the
        first control by the safety layer.
    time_gap_margin_m : float
        d0, the gap kept at standstill (m).
    time_gap_weight : float
        On the squared shortfall of the gap (per m^2), and of the safe-stopping room.
    safe_stop_reaction_s : float
        T_r > 0 holds Gipps' safe-stopping condition at every step of the horizon in every
        scenario, softly with ``time_gap_weight``: the car, braking at
        ``safe_stop_decel_mps2`` after reacting T_r late, stops behind where the predicted
        lead would stop braking at ``safe_stop_lead_decel_mps2``, ``safe_stop_margin_m``
        short of it (the stopped-equivalent lead; docs/design.md §8.1). It is the rule the
        safety layer's cap enforces at the first control, so that the plan no longer runs
        into it. 0, the default, leaves it out (the paper's problem).
    safe_stop_decel_mps2, safe_stop_lead_decel_mps2, safe_stop_margin_m : float
        b, b_lead and the standstill margin of that rule (GLOSA's defaults).
    """

    fuel_per_m: float = 10.0
    gap: float = 1.0
    speed: float = 0.5
    control: float = 1.0
    standstill_gap_m: float = 10.0
    time_headway_s: float = 1.5
    gap_scale_m: float = 5.0
    stop_line_weight: float = 100.0
    stop_line_margin_m: float = 1.0
    advice_change: float = 0.0
    time_gap_s: float = 0.0
    time_gap_margin_m: float = 4.0
    time_gap_weight: float = 50.0
    safe_stop_reaction_s: float = 0.0
    safe_stop_decel_mps2: float = 2.0
    safe_stop_lead_decel_mps2: float = 3.0
    safe_stop_margin_m: float = 3.0

    def __post_init__(self):
        require_non_negative(self, "fuel_per_m", "gap", "speed", "control", "stop_line_weight", "stop_line_margin_m",
                             "standstill_gap_m", "time_headway_s", "advice_change", "time_gap_s",
                             "time_gap_margin_m", "time_gap_weight", "safe_stop_reaction_s", "safe_stop_margin_m")
        require_positive(self, "gap_scale_m", "safe_stop_decel_mps2", "safe_stop_lead_decel_mps2")


@dataclass(frozen=True, eq=False)
class ProblemData:
    """The numbers of one solve.

    Attributes
    ----------
    position_m, speed_mps : float
        Current state.
    target_speed_mps : float
        Eq. 4 target.
    leader_positions_m, leader_speeds_mps : array (M,) or None
        The predecessor's predicted state after each step; ``None`` for the leader.
    stop_line_m : float
        Position of the next stop line (anything when there is none).
    closed_steps : array of bool (M,)
        Steps after which the plan must not be past the line.
    errors_mps2 : array (K, M)
        Error path of each scenario.
    weights : array (K,)
        Scenario probabilities, summing to 1.
    discount_per_step : float
        alpha of Eq. 7; 0 gives the undiscounted Eq. 3.
    committed_mps2 : array (d,)
        Advice already given that a late-reacting driver has yet to act on: the plan's
        first d controls are fixed to it (empty: every control is free).
    lag_factor : float
        a of the driver's response (``sim.messages.DriverResponse``), in [0, 1); 0: no lag.
    gain : float
        g of the driver's response, > 0; 1 as in the paper.
    lagged_mps2 : float
        y_{-1}, the driver's lagged advice before this step acts.
    previous_advice_mps2 : float
        u_{-1}, the advice last given (0 before any), for the advice-change term; in the
        marker formulation the marker last drawn (m/s; the current speed before any).
    driver_response : bool
        Plan through an identified driver response (the problem ``with_response``, whose
        scenarios saturate u^f at the vehicle's limits), even an identity one; False is
        the paper's problem.
    first_marker_cap_mps : float
        The marker formulation's bound on its first free marker, from the safety layer's
        cap on the command (docs/design.md §11.7); inf: none.
    """

    position_m: float
    speed_mps: float
    target_speed_mps: float
    leader_positions_m: np.ndarray | None
    leader_speeds_mps: np.ndarray | None
    stop_line_m: float
    closed_steps: np.ndarray
    errors_mps2: np.ndarray
    weights: np.ndarray
    discount_per_step: float
    committed_mps2: np.ndarray = field(default_factory=lambda: np.zeros(0))
    lag_factor: float = 0.0
    gain: float = 1.0
    lagged_mps2: float = 0.0
    previous_advice_mps2: float = 0.0
    driver_response: bool = False
    first_marker_cap_mps: float = np.inf

    def __post_init__(self):
        require(0.0 <= self.lag_factor < 1.0, "lag_factor", "a number in [0, 1)", self.lag_factor)
        require(self.gain > 0.0, "gain", "a number > 0", self.gain)


class MpcProblem:
    """The NLP of Eq. 3/Eq. 7 for up to ``capacity`` scenarios, as CasADi expressions.

    The cost and speeds of one scenario are one CasADi function, :attr:`scenario`; the NLP
    weighs it over the scenarios either expanded into one expression graph (fast to
    evaluate at small capacities) or mapped over the scenarios (small generated code, so
    it can be compiled at large capacities).

    Parameters
    ----------
    vehicle, fuel : VehicleParams, FuelParams
    weights : MpcWeights
    smoothing : SmoothOps
    horizon : int
        M, the number of control steps.
    step_s : float
        Delta t.
    capacity : int
        Maximum number of scenarios; fewer are padded with weight 0.
    with_response : bool
        Roll the driver's response (lag factor a, gain g) out. Without it u^f = u + omega
        and a, g, y_{-1} are ignored: the paper's problem, built without the response's
        terms so that its numbers stay exactly the same (a = 0, g = 1 give the same plan
        to rounding, but a larger expression graph sums in another order).
    tracking_s : float
        > 0: the marker formulation (module docstring), whose participant closes the gap to
        the drawn speed in ``tracking_s`` (the preview); it implies ``with_response``.
        0: the acceleration formulation.
    tracking_delay_steps : int
        d of the marker formulation: the first d decisions are the committed commands, and
        the tracker reads the speed d steps before the step it acts in.
    fuel_model : str
        The fuel of the cost: ``eq2`` (the paper's, under the smoothed ops), ``eq2-braked``
        (Eq. 2 with the fuel of the speed braked away, :func:`sim.fuel.braked_fuel_rate_mlps`), a model of
        :data:`sim.fuel_fit.FITTED_MODELS` (its smooth fit), ``sumo`` (the mean of those fits) or
        ``sumo-max`` (their smooth maximum; :func:`sim.fuel_fit.objective_rate_mlps`).
    """

    HEAD = 11
    """Scalars at the head of the parameter vector (see :meth:`pack` for the layout)."""
    SIGMA = 6
    """Index of the zeta width sigma in the parameter vector (continuation stages change it)."""
    LAG, GAIN, LAGGED, PREVIOUS_ADVICE = 7, 8, 9, 10
    """Indices of a, g, y_{-1} and u_{-1} in the parameter vector."""

    def __init__(self, vehicle: VehicleParams, fuel: FuelParams, weights: MpcWeights, smoothing: SmoothOps,
                 horizon: int, step_s: float, capacity: int, with_response: bool = False, tracking_s: float = 0.0,
                 tracking_delay_steps: int = 0, fuel_model: str = "eq2"):
        require(tracking_s >= 0, "tracking_s", "a number >= 0", tracking_s)
        require(0 <= tracking_delay_steps < horizon, "tracking_delay_steps", "an integer in [0, horizon)",
                tracking_delay_steps)
        self.vehicle, self.fuel, self.weights, self.smoothing = vehicle, fuel, weights, smoothing
        self.horizon, self.step_s, self.capacity = horizon, step_s, capacity
        self.tracking_s, self.tracking_delay = float(tracking_s), int(tracking_delay_steps) if tracking_s else 0
        self.with_response = with_response or self.tracking_s > 0
        self.fuel_model = fuel_model
        self.n_common = self.HEAD + 3 * horizon
        self.n_params = self.n_common + capacity * (horizon + 1)
        u = ca.SX.sym("u", horizon)
        common = ca.SX.sym("common", self.n_common)
        errors = ca.SX.sym("errors", horizon)
        cost, speeds = self._scenario_terms(u, common, errors)
        self.scenario = ca.Function("mpc_scenario", [u, common, errors], [cost, speeds],
                                    ["u", "common", "errors"], ["cost", "speeds"])

    def _scenario_terms(self, u, common, errors):
        """Cost and the M speeds of one scenario whose error path is ``errors``."""
        M, H, w, dt = self.horizon, self.HEAD, self.weights, self.step_s
        s0, v0, v_target, has_leader, line, alpha, sigma, lag, gain, y, previous = (common[i] for i in range(H))
        lead_s, lead_v, closed = common[H:H + M], common[H + M:H + 2 * M], common[H + 2 * M:H + 3 * M]
        ops = replace(self.smoothing, zeta_width_mps2=sigma)  # a parameter, for continuation in sigma
        s, v, cost, speeds = s0, v0, 0, []
        seen, high_pass = [v0], 0.0  # the speeds at each step's start; the markers' high-pass
        for j in range(M):
            acted = u[j]
            if self.tracking_s > 0:
                acted, high_pass = self._tracked(u, j, seen, previous, high_pass)
                cost += w.advice_change * high_pass ** 2
            if self.with_response:
                y = lag * y + (1.0 - lag) * acted
                uf = self._saturated(gain * y + errors[j])
            else:
                uf = u[j] + errors[j]
            fuel_rate = self._fuel_rate(v, uf, ops)
            s_next, v_next = vehicle_step(s, v, uf, dt, self.vehicle, ops)
            gap = lead_s[j] - s_next
            r = w.standstill_gap_m + w.time_headway_s * (v_next - lead_v[j]) - gap
            c2 = w.gap * (1.0 - ca.tanh((gap - w.standstill_gap_m) / (2.0 * w.gap_scale_m)))
            overrun = smooth_positive(s_next - (line - w.stop_line_margin_m), 0.05)
            cost += (w.fuel_per_m * fuel_rate / (v + 1.0)
                     + has_leader * c2 * smooth_positive(r, 0.1) ** 2
                     + w.speed * (v_next - v_target) ** 2
                     + w.control / (1.0 + alpha * j) * uf * uf
                     + closed[j] * w.stop_line_weight * overrun ** 2)
            if w.advice_change > 0 and not self.tracking_s:  # left out at 0, so the paper's problem is unchanged
                cost += w.advice_change * (u[j] - (previous if j == 0 else u[j - 1])) ** 2
            if w.time_gap_s > 0:  # the car ahead inside the plan; left out at 0, as the paper's problem has it
                shortfall = w.time_gap_margin_m + w.time_gap_s * v_next - (gap - self.vehicle.length_m)
                cost += has_leader * w.time_gap_weight * smooth_positive(shortfall, 0.1) ** 2
            if w.safe_stop_reaction_s > 0:  # Gipps' rule behind the stopped-equivalent lead; left out at 0
                cost += has_leader * w.time_gap_weight * smooth_positive(self._stop_shortfall(gap, v_next, lead_v[j]),
                                                                         0.1) ** 2
            if self.tracking_s > 0:
                cost += SPEED_LIMIT_WEIGHT * ca.fmax(v_next - self.vehicle.v_max_mps, 0.0) ** 2
            speeds.append(v_next)
            seen.append(v_next)
            s, v = s_next, v_next
        return cost, ca.vertcat(*speeds)

    def _fuel_rate(self, v, uf, ops):
        """The rate the objective prices (ml/s): Eq. 2, Eq. 2 with the braked speed's fuel, or a fit."""
        if self.fuel_model == "eq2":
            return fuel_rate_mlps(v, uf, self.vehicle, self.fuel, ops)
        if self.fuel_model == "eq2-braked":
            return fuel_rate_mlps(v, uf, self.vehicle, self.fuel, ops) + braked_fuel_rate_mlps(v, uf, self.fuel, ops)
        return objective_rate_mlps(self.fuel_model, v, uf, self.vehicle, ca.tanh, ca.sqrt)

    def _stop_shortfall(self, gap, speed, lead_speed):
        """How far the room to stop behind the braking lead falls short of what stopping needs (m):
        ``v^2 / (2 b) + v (dt / 2 + T_r)`` against the bumper-to-bumper gap plus the lead's own
        braking distance, less the margin (``assist.glosa.stopping_speed_mps``'s rule)."""
        w = self.weights
        room = gap - self.vehicle.length_m - w.safe_stop_margin_m + lead_speed ** 2 / (2.0 * w.safe_stop_lead_decel_mps2)
        needed = speed ** 2 / (2.0 * w.safe_stop_decel_mps2) + speed * (self.step_s / 2.0 + w.safe_stop_reaction_s)
        return needed - room

    def _tracked(self, x, j: int, seen: list, previous, high_pass):
        """The command acted on at step j in the marker formulation, and the markers' high-pass after it.

        x_j for j < d is a committed command; after, the marker m_j that the tracker saw d
        steps before, with the speed then, ``seen[j - d]``. The high-pass (corner
        :data:`MARKER_CORNER_HZ`) runs over the markers from u_{-1}, the marker last drawn.
        """
        d = self.tracking_delay
        if j < d:
            return x[j], high_pass
        v_seen = seen[j - d]
        command = resistance_mps2(v_seen, self.vehicle) + (x[j] - v_seen) / self.tracking_s
        corner_s = 1.0 / (2.0 * np.pi * MARKER_CORNER_HZ)
        keep = corner_s / (corner_s + self.step_s)
        before = previous if j == d else x[j - 1]
        return command, keep * (high_pass + x[j] - before)

    def _saturated(self, uf):
        """The applied control held within [u_min, u_max], as the vehicle holds it (Eq. 1 clips it).

        A participant's residuals reach well past the paper's +-0.3 m/s^2 (docs/design.md
        §11.2). Box bounds on u that keep every scenario's u^f inside the vehicle's limits
        (the paper's problem) then leave no room to advise at all: with residuals of +-2.6
        m/s^2, u_max - max omega < 0. So the response's problem saturates u^f in each
        scenario, as the vehicle does, and bounds only the nominal response
        (:meth:`control_bounds` with ``saturating``). The clip is exact, not smoothed, so a
        scenario inside the limits is exactly the paper's; its kink is met only by
        scenarios at a limit.
        """
        low, high = self.vehicle.u_min_mps2, self.vehicle.u_max_mps2
        if self.tracking_s > 0:  # a tracker's command saturates often (a marker far below the speed)
            return _rounded_clip(uf, low, high, SATURATION_BLEND_MPS2)
        return ca.fmin(ca.fmax(uf, low), high)

    def nlp(self, mapped: bool = False) -> dict:
        """The NLP ``{x, p, f, g}``: x = u, g = every scenario's speeds (scenario-major).

        ``mapped`` builds it as an MX graph that maps :attr:`scenario` over the scenarios;
        otherwise every scenario is expanded into one SX graph.
        """
        M, K, nc = self.horizon, self.capacity, self.n_common
        sym = ca.MX.sym if mapped else ca.SX.sym
        u, p = sym("u", M), sym("p", self.n_params)
        common, errors = p[:nc], ca.reshape(p[nc:nc + K * M], M, K)  # column l is scenario l
        probs = p[nc + K * M:]
        if mapped:
            costs, speeds = self.scenario.map(K, "serial")(u, ca.repmat(common, 1, K), errors)
            return {"x": u, "p": p, "f": ca.mtimes(costs, probs), "g": ca.vec(speeds)}
        terms = [self.scenario(u, common, errors[:, l]) for l in range(K)]
        return {"x": u, "p": p, "f": sum(probs[l] * terms[l][0] for l in range(K)),
                "g": ca.vertcat(*(t[1] for t in terms))}

    def derivatives(self, mapped: bool = False, options: dict | None = None) -> dict:
        """The NLP's first and second derivatives, built per scenario and then weighed.

        Returns CasADi functions with the signatures ``sqpmethod`` expects for its options
        ``jac_fg`` (x, p -> f, grad_f_x, g, jac_g_x) and ``hess_lag`` (x, p, lam_f, lam_g ->
        hess_gamma_x_x). Differentiating one scenario and summing is 2-3 times cheaper to
        evaluate than differentiating the weighted sum CasADi would build itself.
        ``options`` go to both functions (e.g. to compile them).
        """
        options = options or {}
        M, K, nc = self.horizon, self.capacity, self.n_common
        u, common, errors = ca.SX.sym("u", M), ca.SX.sym("common", nc), ca.SX.sym("errors", M)
        weight, multipliers = ca.SX.sym("weight"), ca.SX.sym("multipliers", M)
        cost, speeds = self.scenario(u, common, errors)
        first = ca.Function("mpc_scenario_jac", [u, common, errors],
                            [cost, ca.gradient(cost, u), speeds, ca.jacobian(speeds, u)])
        second = ca.Function("mpc_scenario_hess", [u, common, errors, weight, multipliers],
                             [ca.densify(ca.hessian(weight * cost + ca.dot(multipliers, speeds), u)[0])])
        sym = ca.MX.sym if mapped else ca.SX.sym
        x, p, lam_f, lam_g = sym("x", M), sym("p", self.n_params), sym("lam_f"), sym("lam_g", K * M)
        shared, paths = p[:nc], ca.reshape(p[nc:nc + K * M], M, K)
        probs = p[nc + K * M:]
        duals = ca.reshape(lam_g, M, K)
        if mapped:
            costs, grads, g, jac = first.map(K, "serial")(x, ca.repmat(shared, 1, K), paths)
            hess = second.map(K, "serial")(x, ca.repmat(shared, 1, K), paths, (lam_f * probs).T, duals)
            hess = ca.mtimes(hess, ca.repmat(ca.DM.eye(M), K, 1))
            f, grad, g, jac = ca.mtimes(costs, probs), ca.mtimes(grads, probs), ca.vec(g), \
                ca.vertcat(*ca.horzsplit(jac, M))
        else:
            parts = [first(x, shared, paths[:, l]) for l in range(K)]
            f = sum(probs[l] * parts[l][0] for l in range(K))
            grad = sum(probs[l] * parts[l][1] for l in range(K))
            g, jac = ca.vertcat(*(q[2] for q in parts)), ca.vertcat(*(q[3] for q in parts))
            hess = sum(second(x, shared, paths[:, l], lam_f * probs[l], duals[:, l]) for l in range(K))
        return {"jac_fg": ca.Function("nlp_jac_fg", [x, p], [f, grad, g, jac], ["x", "p"],
                                      ["f", "grad_f_x", "g", "jac_g_x"], options),
                "hess_lag": ca.Function("nlp_hess_l", [x, p, lam_f, lam_g], [hess], ["x", "p", "lam_f", "lam_g"],
                                        ["hess_gamma_x_x"], options)}

    def pack(self, data: ProblemData) -> np.ndarray:
        """The parameter vector of ``data``, padding unused scenarios with weight 0.

        Layout (M = horizon, K = capacity):

        ====================  =====================================================
        index                 value
        ====================  =====================================================
        0 .. 5                s_0, v_0, v_target, has_leader (0/1), stop line, alpha
        6 (:attr:`SIGMA`)     sigma, the zeta width
        7 .. 10               a (:attr:`LAG`), g (:attr:`GAIN`), y_{-1} (:attr:`LAGGED`),
                              u_{-1} (:attr:`PREVIOUS_ADVICE`)
        HEAD .. HEAD+3M       the leader's positions, its speeds, the closed steps (M each)
        then K * M            the scenarios' error paths, scenario-major
        then K                the scenarios' probabilities
        ====================  =====================================================
        """
        M, K = self.horizon, self.capacity
        if not self.with_response and (data.lag_factor != 0.0 or data.gain != 1.0):
            raise ValueError("a driver with a lag or a gain needs a problem built with_response")
        if self.tracking_s > 0 and len(data.committed_mps2) != self.tracking_delay:
            raise ValueError(f"the marker problem was built for {self.tracking_delay} committed commands, "
                             f"not {len(data.committed_mps2)}")
        errors, weights = np.atleast_2d(np.asarray(data.errors_mps2, dtype=float)), np.asarray(data.weights, float)
        n = errors.shape[0]
        if n > K:
            raise ValueError(f"{n} scenarios exceed the problem's capacity of {K}")
        padded = np.empty((K, M))
        padded[:n] = errors
        padded[n:] = errors[0]  # copies of a real scenario: no new constraints, no weight
        probs = np.zeros(K)
        probs[:n] = weights
        has_leader = data.leader_positions_m is not None
        lead_s = data.leader_positions_m if has_leader else np.full(M, data.position_m + 1e4)
        lead_v = data.leader_speeds_mps if has_leader else np.zeros(M)
        head = [data.position_m, data.speed_mps, data.target_speed_mps, float(has_leader), data.stop_line_m,
                data.discount_per_step, self.smoothing.zeta_width_mps2,
                data.lag_factor, data.gain, data.lagged_mps2, data.previous_advice_mps2]
        return np.concatenate([head, lead_s, lead_v, np.asarray(data.closed_steps, dtype=float),
                               padded.ravel(), probs])

    def speed_limits(self, committed_steps: int = 0) -> np.ndarray:
        """Upper bounds on g, every scenario's speed after each step (scenario-major).

        The speeds after the first ``committed_steps`` steps follow from advice already
        given, so no plan can change them; only the later ones are held to v_max.
        """
        if self.tracking_s > 0:  # the marker formulation prices the limit instead
            return np.full(self.horizon * self.capacity, np.inf)
        per_step = np.where(np.arange(self.horizon) < committed_steps, np.inf, self.vehicle.v_max_mps)
        return np.tile(per_step, self.capacity)

    def control_bounds(self, errors_mps2: np.ndarray, committed_mps2: np.ndarray | tuple = (),
                       lag_factor: float = 0.0, gain: float = 1.0, saturating: bool = False,
                       first_marker_cap_mps: float = np.inf) -> tuple[np.ndarray, np.ndarray]:
        """Box bounds on u that keep u^f = g y + omega within [u_min, u_max] in every scenario.

        The applied control at step j stays in the box when ``y_j`` lies in
        ``[(u_min - min_l omega_l(j)) / g, (u_max - max_l omega_l(j)) / g]``. Without a lag
        (a = 0) y_j = u_j, so these are the bounds on u_j (for g = 1 exactly the paper's
        ``[u_min - min_l omega_l(j), u_max - max_l omega_l(j)]``). With a lag, y_j is a
        convex combination of y_{-1} and u_0..u_j (weights a^{j+1} and (1 - a) a^{j-i}),
        so u_i is held to the intersection of these intervals over the steps j >= i it
        feeds: then every y_j is in its interval whenever y_{-1} is. (A y_{-1} outside
        them, from a driver who overshot, can take u^f out of the box by at most
        g a^{j+1} times its excess; the simulator clips the applied control anyway.)

        With ``saturating`` (the response's problem, whose scenarios saturate u^f as the
        vehicle does) the errors are left out: only the nominal response g y_j is held to
        [u_min, u_max].

        The first ``len(committed_mps2)`` controls are fixed to the advice already given.

        In the marker formulation the free decisions are drawn speeds, within [0, v_max],
        the first of them at most ``first_marker_cap_mps`` (the safety layer's cap inside
        the plan, so that the rest of the plan knows of it).
        """
        d = len(committed_mps2)
        if self.tracking_s > 0:
            lower, upper = np.zeros(self.horizon), np.full(self.horizon, self.vehicle.v_max_mps)
            upper[d] = min(upper[d], max(first_marker_cap_mps, 0.0))
            lower[:d] = upper[:d] = committed_mps2
            return lower, upper
        errors = np.atleast_2d(errors_mps2)
        if saturating:
            errors = np.zeros_like(errors[:1])
        lower, upper = self.vehicle.u_min_mps2 - errors.min(axis=0), self.vehicle.u_max_mps2 - errors.max(axis=0)
        if gain != 1.0:
            lower, upper = lower / gain, upper / gain
        if lag_factor > 0.0:  # hold u_i to every later step's interval (running extremes from the end)
            lower = np.maximum.accumulate(lower[::-1])[::-1]
            upper = np.minimum.accumulate(upper[::-1])[::-1]
        lower[:d] = upper[:d] = committed_mps2
        return lower, upper


def _rounded_clip(x, low: float, high: float, blend: float):
    """x clipped to [low, high], the corners rounded by parabolas over ``blend`` either side of each
    limit: exactly x between ``low + blend`` and ``high - blend``, once differentiable everywhere."""
    upper = high - (high + blend - x) ** 2 / (4.0 * blend)
    lower = low + (x - low + blend) ** 2 / (4.0 * blend)
    inside = ca.if_else(x > high - blend, ca.if_else(x < high + blend, upper, high), x)
    return ca.if_else(x < low + blend, ca.if_else(x > low - blend, lower, low), inside)
