"""Every constant of the navigation's control, grouped by what it governs, each group validated
when it is made. docs/deviations.md says which choices depart from the paper and why.

`ControlParams.of(method=..., **values)` takes the constants by name, whatever their group
(the names are unique across groups), as `qvs-nav experiment --param NAME=VALUE` gives them.
"""

from dataclasses import dataclass, field, fields, replace

METHODS = ("qualitative", "ibvs-each", "ibvs-skip")


def _choice(name: str, value, allowed: tuple) -> None:
    if value not in allowed:
        raise ValueError(f"{name} must be one of {', '.join(map(repr, allowed))}, got {value!r}")


@dataclass(frozen=True)
class LawParams:
    """The qualitative law of section 2.3 (eqs. 7-20) and the geometry it is computed from."""

    gain: float = 0.5  # lambda of eqs. 6-7
    k: float = 10.0  # sharpness of h_k (eq. 11)
    area_freedom: float = 0.2  # p: a_n kept in [1 - p, 1 + p] (section 2.3.2)
    free_margin_px: float = 40.0  # alpha: I_free is the image shrunk by this (section 2.3.3)
    theta_bound: float = 0.2  # p_theta (rad): the orientation kept in [-p_theta, p_theta]
    thetau_axes: tuple = (0, 1)  # the rotations V_thetau controls (the paper: x and y)
    orientation: str = "tilt"  # V_thetau on the optical-axis "tilt", or "thetau" (literal)
    z_star: float = 1.0  # Z* of eq. 17
    plane_distance: float = 1.0  # d_{i+1} of L_s (unknown: it scales the translation gain)
    points_in_vs: str = "predicted"  # V_s, V_an on every point predicted in front, or "visible"
    balance_vs: bool = True  # the V_s block scaled by 1/sqrt(n) against V_an's one row
    thetau_weight: float = 3.0  # weight of the orientation rows
    homography_threshold_px: float = 2.0  # the fits to psi_{i+1}, and the essential matrix's
    min_geometry_points: int = 12  # inliers for the homography to psi_{i+1}
    normal_prior: str = "previous"  # decomposition ties: the "previous" normal or "optical_axis"
    tilt_in_view: bool = True  # only decompositions whose psi_{i+1} axis points into the image

    def __post_init__(self):
        _choice("orientation", self.orientation, ("tilt", "thetau"))
        _choice("points_in_vs", self.points_in_vs, ("predicted", "visible"))
        _choice("normal_prior", self.normal_prior, ("previous", "optical_axis"))
        if not (self.gain > 0 and self.k > 0 and 0 < self.area_freedom < 1):
            raise ValueError(
                f"gain and k must be positive and area_freedom in (0, 1), got {self.gain}, "
                f"{self.k}, {self.area_freedom}"
            )
        if self.min_geometry_points < 4:
            raise ValueError(f"min_geometry_points must be >= 4, got {self.min_geometry_points}")


@dataclass(frozen=True)
class InterestParams:
    """Step 4 of Fig. 3, the interest set, and the switches of the two IBVS baselines."""

    min_visible: int = 4  # points of M_i in view for it to be an interest set ...
    interest_share: float = 0.0  # ... and this share of M_i (0: the literal "some points")
    skip_share: float = 0.5  # Method 2: share of M_j in view to switch to psi_{j+1}
    switch_tolerance: float = 0.01  # Method 1: RMS error (normalized) to switch to psi_{j+1}

    def __post_init__(self):
        if self.min_visible < 1 or not 0 <= self.interest_share <= 1:
            raise ValueError(
                f"min_visible must be >= 1 and interest_share in [0, 1], got "
                f"{self.min_visible}, {self.interest_share}"
            )


@dataclass(frozen=True)
class FinalParams:
    """The final IBVS on psi_N (section 2.3.5, eq. 6), its end test, and the planar robot's
    approach to psi_N."""

    final_share: float = 0.8  # share of M_{N-1} in view to switch to the IBVS on psi_N ...
    final_in_intervals: bool = False  # ... and, if set, a_n and the orientation in intervals
    ibvs_matrix: str = "mean"  # IBVS interaction matrix: "current" L_s or "mean" (L_s + L_s*)/2
    goal_tolerance: float = 0.002  # RMS error (normalized: 1 px at f = 500) that ends the task
    final_progress: float = 0.01  # converged: the median error falls by less than this share
    plateau_tolerance: float = 0.01  # a converged error under this is done, else stalled
    outlier_floor: float = 0.02  # consistent_points' floor (normalized: 10 px at f = 500)
    planar_approach: str = "polar"  # a planar robot reaches psi_N by the "polar" law, or "ibvs"
    polar_gains: tuple = (0.5, 1.5, -0.5)  # k_rho, k_alpha, k_beta (unicycle.polar_velocity)
    polar_handover: float = 0.03  # median error (15 px) under which the IBVS takes over ...
    polar_handover_frames: int = 3  # ... on this many frames in a row, the goal's set in view
    polar_max_angle_deg: float = 60.0  # bearings beyond this: the IBVS's command that frame
    goal_depth_baseline: float = 0.3  # ||t/d|| under which psi_N's depths are carried ...
    goal_depth_error: float = 0.1  # ... once the median error is under this (50 px) ...
    goal_depth_frames: int = 300  # ... from eq. 5's of this many frames before (0: eq. 5)
    goal_rotation_deg: float = 4.0  # done needs the view-to-psi_N rotation under this ...
    goal_t_over_d: float = 0.05  # ... and ||t/d|| under this, where the geometry is known

    def __post_init__(self):
        _choice("ibvs_matrix", self.ibvs_matrix, ("mean", "current"))
        _choice("planar_approach", self.planar_approach, ("polar", "ibvs"))
        if self.polar_handover_frames < 1:
            raise ValueError(
                f"polar_handover_frames must be at least 1, got {self.polar_handover_frames}"
            )
        if not 0 < self.final_share <= 1 or self.goal_depth_frames < 0:
            raise ValueError(
                f"final_share must be in (0, 1] and goal_depth_frames >= 0, got "
                f"{self.final_share}, {self.goal_depth_frames}"
            )


@dataclass(frozen=True)
class RecoveryParams:
    """Stalls: of the qualitative law on an interest set, and of the final IBVS."""

    stall_speed: float = 0.01  # mean speed over stall_time (m/s and rad/s) under this ...
    stall_time: float = 2.0  # ... for this long (s), no new interest set: a stall
    recovery: str = "advance"  # on a stall: "advance" to M_{i+1}, or "tighten" I_free first
    tighten_px: float = 60.0  # "tighten": margin added to alpha at each stall on one set
    max_tightening: int = 2  # "tighten": stalls tightened on one set before M_{i+1}
    final_recoveries: int = 2  # position-based approaches to psi_N after a final stall
    final_recovery_time: float = 4.0  # each for at most this long (s) ...
    final_recovery_share: float = 0.5  # ... or until the error is under this share of the stall's
    final_recovery_growth: float = 3.0  # ... or over this multiple of it

    def __post_init__(self):
        _choice("recovery", self.recovery, ("advance", "tighten"))
        if not (
            self.final_recoveries >= 0
            and self.final_recovery_time > 0
            and 0 <= self.final_recovery_share <= 1 <= self.final_recovery_growth
        ):
            raise ValueError(
                "final recoveries need final_recoveries >= 0, final_recovery_time > 0 and "
                "final_recovery_share <= 1 <= final_recovery_growth, got "
                f"{self.final_recoveries}, {self.final_recovery_time}, "
                f"{self.final_recovery_share}, {self.final_recovery_growth}"
            )
        if not (self.stall_speed >= 0 and self.stall_time > 0):
            raise ValueError(
                f"stall_speed must be >= 0 and stall_time > 0, got {self.stall_speed}, "
                f"{self.stall_time}"
            )


@dataclass(frozen=True)
class Limits:
    """The command's saturation."""

    max_velocity: tuple = (0.2, 0.2, 0.2, 0.6, 0.6, 0.6)  # per axis, m/s and rad/s

    def __post_init__(self):
        if len(self.max_velocity) != 6 or not all(v > 0 for v in self.max_velocity):
            raise ValueError(f"max_velocity must be 6 positive numbers, got {self.max_velocity}")


GROUPS = {
    "law": LawParams,
    "interest": InterestParams,
    "final": FinalParams,
    "recovery": RecoveryParams,
    "limits": Limits,
}


@dataclass(frozen=True)
class ControlParams:
    """The method (Method 3, `qualitative`, the paper's; Method 1 `ibvs-each`; Method 2
    `ibvs-skip`) and the constants of each part of the control."""

    method: str = "qualitative"
    law: LawParams = field(default_factory=LawParams)
    interest: InterestParams = field(default_factory=InterestParams)
    final: FinalParams = field(default_factory=FinalParams)
    recovery: RecoveryParams = field(default_factory=RecoveryParams)
    limits: Limits = field(default_factory=Limits)

    def __post_init__(self):
        _choice("method", self.method, METHODS)

    @classmethod
    def of(cls, method: str = "qualitative", **values) -> "ControlParams":
        """The defaults with the named constants changed, whatever their groups."""
        return cls(method=method).with_values(**values)

    def with_values(self, **values) -> "ControlParams":
        """A copy with the named constants changed (`method` among them, or any group's)."""
        groups = {name: {} for name in GROUPS}
        method = values.pop("method", self.method)
        for name, value in values.items():
            group = GROUP_OF.get(name)
            if group is None:
                raise ValueError(f"unknown control parameter {name!r}; known: {', '.join(NAMES)}")
            groups[group][name] = value
        return replace(
            self,
            method=method,
            **{g: replace(getattr(self, g), **v) for g, v in groups.items() if v},
        )


GROUP_OF = {f.name: group for group, kind in GROUPS.items() for f in fields(kind)}
NAMES = tuple(GROUP_OF)
TYPES = {f.name: f.type for kind in GROUPS.values() for f in fields(kind)}
