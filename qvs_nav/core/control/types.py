"""What the control hands back each frame: the state of the navigation and the command."""

from dataclasses import dataclass, field
from enum import StrEnum

import numpy as np


class State(StrEnum):
    """The navigation's state, as the servo_controller's status reports it."""

    QUALITATIVE = "qualitative"  # the qualitative law on the interest set M_i
    IBVS = "ibvs"  # a baseline's IBVS on psi_{j+1}
    FINAL = "final"  # the IBVS on psi_N (section 2.3.5)
    RECOVERY = "recovery"  # position-based approach to psi_N after a stall of the final IBVS
    DONE = "done"  # the goal view reached: zero velocity from now on
    STALLED = "stalled"  # the final IBVS converged away from psi_N: zero velocity
    LOST = "lost"  # too few points of the interest set in view: zero velocity
    STOPPED = "stopped"  # no velocity could be computed for this frame (the caller's)


ENDED = (State.DONE, State.STALLED)


@dataclass
class Command:
    velocity: np.ndarray  # (vx, vy, vz, wx, wy, wz), camera frame, saturated
    state: State
    interest: int  # index i of the interest set M_i (or of the set servoed on)
    visible: int  # points of that set in view
    objectives: dict = field(default_factory=dict)  # V_s, V_an, V_thetau; or the IBVS's errors


def stop(state: State, index: int, counts: list) -> Command:
    """A zero command in `state` on M_index."""
    return Command(np.zeros(6), state, index, counts[index] if index < len(counts) else 0)
