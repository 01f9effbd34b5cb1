"""The final IBVS of a camera that cannot roll (camera5), on a virtual camera that can.

A rotation about the optical centre moves every normalized point by the same 2-D rotation,
whatever its depth: rolling a camera by phi and rotating its image by -phi are one thing. The
virtual camera is the real one turned by phi about its optical axis (scene_T_virtual =
scene_T_real Rz(phi)); it sees x_v = R2(phi)^T x. Eq. 6 on x_v gives a 6-DOF twist (v, w) of
the virtual camera; the real camera carries out its translation and its rotations about x and
y, Rz(phi) v and Rz(phi) w less its z component, and phi turns at w_z: the virtual camera then
moves by exactly (v, w). A deviation from eq. 6 for this robot only, where the least squares
over its five columns cannot remove the error of a roll it gathered on the way (rotations about
two axes do not commute) and trades it for a translation and a tilt.
"""

import numpy as np

from qvs_nav.core.control.law import saturate
from qvs_nav.core.geometry.rotation import rotation_from_thetau


def _roll(angle: float) -> np.ndarray:
    """Rz(angle)."""
    return rotation_from_thetau(np.array([0.0, 0.0, angle]))


class VirtualRoll:
    """phi and the commanded w_z that turns it, integrated over the time to the next iteration."""

    def __init__(self):
        self.angle = 0.0
        self._last = None  # (t, w_z) of the last command

    def view(self, points: np.ndarray, t: float) -> np.ndarray:
        """The virtual camera's normalized points x_v = R2(phi)^T x at time t (rows; NaN stays
        NaN),
        phi first turned by the last command's w_z over the time since it was given."""
        if self._last is not None:
            self.angle += self._last[1] * (t - self._last[0])
            self._last = None
        return np.asarray(points, float) @ _roll(self.angle)[:2, :2]

    def hold(self) -> None:
        """The last command was not carried out (the robot moved by another law, without w_z):
        phi stays as it is."""
        self._last = None

    def command(self, twist: np.ndarray, t: float, limits) -> np.ndarray:
        """The real camera's twist for the virtual camera's `twist`, saturated per axis (w_z, which
        turns phi, included) keeping the direction; its w_z is zero."""
        R = _roll(self.angle)
        u = saturate(np.concatenate([R @ twist[:3], R @ twist[3:]]), limits)
        self._last = (t, float(u[5]))
        return np.append(u[:5], 0.0)
