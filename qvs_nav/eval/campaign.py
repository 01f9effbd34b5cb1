"""Fault-injection campaigns: many closed-loop runs from randomized starts around psi_0.

Each run starts at psi_0 moved by a random translation (uniform in a ball of radius
`position_spread`, metres) and a random rotation (uniform axis, angle uniform up to
`rotation_spread_deg`), both expressed in the camera frame of psi_0 and restricted to the poses
the robot can take: its rotations, and its translations (for the planar robot, which drives
along z only, its whole plane x-z), so a planar robot stays on its plane. Run k has its own seed
for the
start, the pixel noise, the faults and the delays, so any run can be repeated alone.
The faults are described by a short text (`parse_conditions`).
"""

from dataclasses import dataclass, replace

import numpy as np

from qvs_nav.core.control.mounting import axle_to_camera
from qvs_nav.core.errors import FaultSpecError
from qvs_nav.core.geometry.pose import invert, pose_to_vector
from qvs_nav.core.geometry.rotation import rotation_from_thetau
from qvs_nav.eval.runner import Conditions, RunResult
from qvs_nav.eval.scenarios import Scenario
from qvs_nav.sim.faults import Faults
from qvs_nav.sim.robot import dof_mask

FAILURES = ("lost tracking", "left the view", "stall", "timeout", "done away", "collided")
# A run the controller ends `done` is judged by the simulator's truth: over 10 cm or 10 deg from
# psi_N it failed, "done away" (its end test met in a wrong place). A planar robot ends with a
# lateral offset of a few cm, a 5-DOF camera with the roll its route gave it (a few degrees).
GOAL_RADIUS_M, GOAL_ANGLE_DEG = 0.1, 10.0

# The combined faults: noise sigma 3, 20 % dropped frames, 30 % of the image occluded
# for a second (from t = 2 s), gain 0.7-1.3, 50 +- 20 ms from image to command.
COMBINED = "noise=3,drop=0.2,occluder=0.3:1:2,gain=0.7:1.3,latency=0.05:0.02"


@dataclass(frozen=True)
class StartSpread:
    position: float = 0.03  # m
    rotation_deg: float = 3.0


def _in_ball(rng, allowed: np.ndarray, radius: float) -> np.ndarray:
    """A point uniform in the ball of `radius` of the subspace of the allowed axes."""
    out = np.zeros(3)
    d = int(allowed.sum())
    if d == 0 or radius <= 0:
        return out
    direction = rng.normal(size=d)
    out[allowed] = direction / np.linalg.norm(direction) * radius * rng.uniform() ** (1.0 / d)
    return out


def perturbed_start(
    start: np.ndarray, kinematics: str, spread: StartSpread, rng, mount: np.ndarray = None
) -> np.ndarray:
    """psi_0 moved by a random translation and rotation within the robot's degrees of freedom;
    a diffdrive robot's base (mount: base_T_camera) on its floor, as a planar robot's camera."""
    if mount is not None:
        on_base = axle_to_camera(mount)
        base = perturbed_start(start @ invert(on_base), "planar", spread, rng)
        return base @ on_base
    mask = dof_mask(kinematics)
    moving = mask[:3] | (np.array([True, False, True]) if kinematics == "planar" else False)
    pose = np.array(start, float)
    offset = _in_ball(rng, moving, spread.position)
    thetau = _in_ball(rng, mask[3:], 1.0)
    if np.linalg.norm(thetau) > 0:  # a uniform angle, not a uniform point of the ball
        thetau *= np.radians(spread.rotation_deg) * rng.uniform() / np.linalg.norm(thetau)
    out = pose.copy()
    out[:3, 3] = pose[:3, 3] + pose[:3, :3] @ offset
    out[:3, :3] = pose[:3, :3] @ rotation_from_thetau(thetau)
    return out


def _numbers(key: str, text: str, count: tuple) -> list:
    try:
        values = [float(v) for v in text.split(":")]
    except ValueError:
        raise FaultSpecError(f"faults: {key}={text}: expected numbers separated by ':'") from None
    if not count[0] <= len(values) <= count[1]:
        raise FaultSpecError(f"faults: {key}={text}: expected {count[0]} to {count[1]} numbers")
    return values


def parse_conditions(text: str, max_replans: int = 3) -> Conditions:
    """Conditions from 'key=value,...' ('combined' stands for COMBINED; '' or 'none': no faults).

    noise=SIGMA (grey levels) | gain=LO:HI[:PERIOD] | blur=PX | occluder=SHARE[:DURATION[:START]]
    | drop=SHARE | freeze=START:DURATION | bad=SHARE | latency=MEAN:JITTER (image to command, s)
    | frame_latency=MEAN:JITTER (capture to controller, s).
    """
    faults, conditions = {}, {"max_replans": max_replans}
    text = text.strip()
    for item in [] if text in ("", "none") else text.replace("combined", COMBINED).split(","):
        key, _, value = item.partition("=")
        key = key.strip()
        if key == "noise":
            conditions["noise_sigma"] = _numbers(key, value, (1, 1))[0]
        elif key == "gain":
            v = _numbers(key, value, (2, 3))
            faults.update(gain_range=(v[0], v[1]), **({"gain_period": v[2]} if len(v) > 2 else {}))
        elif key == "blur":
            faults["blur_px"] = _numbers(key, value, (1, 1))[0]
        elif key == "occluder":
            v = _numbers(key, value, (1, 3))
            faults.update(zip(("occluder_share", "occluder_duration", "occluder_start"), v))
        elif key == "drop":
            faults["drop_share"] = _numbers(key, value, (1, 1))[0]
        elif key == "freeze":
            faults.update(zip(("freeze_start", "freeze_duration"), _numbers(key, value, (2, 2))))
        elif key == "bad":
            faults["bad_share"] = _numbers(key, value, (1, 1))[0]
        elif key in ("latency", "frame_latency"):
            conditions["command_latency" if key == "latency" else key] = tuple(
                _numbers(key, value, (2, 2))
            )
        else:
            raise FaultSpecError(
                f"faults: unknown fault {key!r}; known: noise, gain, blur, occluder, drop, "
                "freeze, bad, latency, frame_latency"
            )
    return Conditions(faults=Faults(**faults), **conditions)


def run_conditions(conditions: Conditions, seed: int, index: int) -> Conditions:
    """The campaign's conditions for run `index`: its own seeds for noise, faults and delays."""
    run_seed = seed * 100003 + index
    return replace(conditions, seed=run_seed, faults=replace(conditions.faults, seed=run_seed + 1))


def run_scenario(scenario: Scenario, spread: StartSpread, seed: int, index: int) -> Scenario:
    """The scenario of run `index`: psi_0 perturbed with the run's own generator."""
    rng = np.random.default_rng([seed, index])
    return replace(
        scenario,
        start=perturbed_start(
            scenario.start, scenario.kinematics, spread, rng, scenario.base_T_camera
        ),
    )


def run_row(index: int, result: RunResult, start: np.ndarray) -> dict:
    """One run of the campaign as a JSON row."""
    keys = (
        "success",
        "failure",
        "reason",
        "iterations",
        "path_length",
        "final_translation_error",
        "final_rotation_error_deg",
        "replans",
        "frames_lost",
        "final_speed",
        "min_visible_points",
    )
    row = {"run": index, **{k: getattr(result, k) for k in keys}}
    row.update(stalls=len(result.stalls), start=pose_to_vector(start).tolist())
    return judged(row)


def judged(row: dict) -> dict:
    """The row with the simulator's truth as the last word: `done` beyond GOAL_RADIUS_M or
    GOAL_ANGLE_DEG of psi_N is a failure, "done away"."""
    error, angle = row["final_translation_error"], row["final_rotation_error_deg"]
    if row["success"] and (error > GOAL_RADIUS_M or angle > GOAL_ANGLE_DEG):
        return {
            **row,
            "success": False,
            "failure": "done away",
            "reason": (
                f"the end test was met {error:.3f} m and {angle:.1f} deg from psi_N "
                f"(the simulator's truth)"
            ),
        }
    return row


def _stats(values: list) -> dict:
    if not values:
        return {}
    v = np.asarray(values, float)
    return {
        "median": float(np.median(v)),
        "mean": float(v.mean()),
        "p95": float(np.percentile(v, 95)),
        "min": float(v.min()),
        "max": float(v.max()),
    }


def summarize(rows: list) -> dict:
    """Success rate, failures by class, statistics of the successful runs, and safe stops: the
    failed runs that ended with the robot stopped and a reason reported."""
    ok = [r for r in rows if r["success"]]
    failed = [r for r in rows if not r["success"]]
    return {
        "runs": len(rows),
        "success_rate": len(ok) / len(rows) if rows else 0.0,
        "failures": {c: sum(r["failure"] == c for r in failed) for c in FAILURES},
        "safe_stops": sum(r["final_speed"] == 0.0 and bool(r["reason"]) for r in failed),
        "path_length": _stats([r["path_length"] for r in ok]),
        "final_translation_error": _stats([r["final_translation_error"] for r in ok]),
        "final_rotation_error_deg": _stats([r["final_rotation_error_deg"] for r in ok]),
        "iterations": _stats([r["iterations"] for r in ok]),
        "replans": sum(r["replans"] for r in rows),
    }
