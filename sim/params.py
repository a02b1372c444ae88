"""Physical parameters of the vehicle (Eq. 1) and of its fuel map (Eq. 2).

Defaults are the paper's values (Section IV, from Kamal et al. 2010/2013) except
where a docstring says the paper does not give them.
"""

from dataclasses import dataclass

from sim.validation import require, require_non_negative, require_positive

GRAVITY_MPS2 = 9.81
KMH_PER_MPS = 3.6
"""km/h in one m/s: the HUD shows speeds in km/h."""


@dataclass(frozen=True)
class VehicleParams:
    """Longitudinal vehicle model of Eq. 1 and its limits.

    Attributes
    ----------
    mass_kg, frontal_area_m2, drag_coefficient, air_density_kgpm3 :
        M_h, A_v, C_D and rho_a of Eq. 1.
    rolling_coefficient :
        mu; the paper does not give it (0.015 is this project's choice).
    grade_rad :
        Road grade theta (small-angle form, as in the paper).
    u_min_mps2, u_max_mps2 :
        Bounds on the applied control u^f; the paper gives only u_max (u_min is ours).
    v_min_mps, v_max_mps :
        Speed limits of the road.
    length_m :
        Vehicle length, used for bumper-to-bumper gaps and collisions (ours).
    """

    mass_kg: float = 1200.0
    frontal_area_m2: float = 2.5
    drag_coefficient: float = 0.32
    air_density_kgpm3: float = 1.184
    rolling_coefficient: float = 0.015
    grade_rad: float = 0.0
    u_min_mps2: float = -3.0
    u_max_mps2: float = 2.0
    v_min_mps: float = 0.0
    v_max_mps: float = 20.0
    length_m: float = 4.5

    def __post_init__(self):
        require_positive(self, "mass_kg", "frontal_area_m2", "air_density_kgpm3", "v_max_mps", "length_m")
        require_non_negative(self, "drag_coefficient", "rolling_coefficient")
        require(self.u_min_mps2 < 0 < self.u_max_mps2, "u_min_mps2",
                "u_min_mps2 < 0 < u_max_mps2", (self.u_min_mps2, self.u_max_mps2))
        require(0 <= self.v_min_mps < self.v_max_mps, "v_min_mps",
                "0 <= v_min_mps < v_max_mps", (self.v_min_mps, self.v_max_mps))

    @property
    def drag_per_mass(self) -> float:
        """k_d = C_D rho_a A_v / (2 M_h), in 1/m."""
        return self.drag_coefficient * self.air_density_kgpm3 * self.frontal_area_m2 / (2.0 * self.mass_kg)

    @property
    def rolling_mps2(self) -> float:
        """Rolling-resistance deceleration mu g, in m/s^2."""
        return self.rolling_coefficient * GRAVITY_MPS2

    @property
    def grade_mps2(self) -> float:
        """Grade deceleration g theta, in m/s^2."""
        return GRAVITY_MPS2 * self.grade_rad


@dataclass(frozen=True)
class FuelParams:
    """Coefficients of the fuel-rate model of Eq. 2 (ml/s).

    ``b0..b3`` give the cruise rate, ``c0..c2`` the acceleration rate and
    ``idle_rate_mlps`` is F_d, the rate while braking or standing.
    """

    b0: float = 0.1569
    b1: float = 2.450e-2
    b2: float = -7.415e-4
    b3: float = 5.975e-5
    c0: float = 0.07224
    c1: float = 9.681e-2
    c2: float = 1.075e-3
    idle_rate_mlps: float = 0.1

    def __post_init__(self):
        require_non_negative(self, "idle_rate_mlps")
