"""Step 4 of Fig. 3: the interest set M_i, kept monotone, and the stalls of the law on it."""

from collections import deque

import numpy as np

from qvs_nav.core.control.params import ControlParams
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.points import placed
from qvs_nav.core.path import ImagePath


class InterestSet:
    """The interest set of one image path: chosen by step 4, never going back while it keeps
    usable points, advanced past a stall. `on_switch` is called on every change."""

    def __init__(
        self,
        path: ImagePath,
        camera: Camera,
        params: ControlParams,
        stalls: list,
        on_switch=lambda: None,
    ):
        self.path, self.camera, self.params = path, camera, params
        self.index = 0
        self.tightened = 0  # stalls on this set that shrank I_free ("tighten")
        self.switches = []  # times of the changes
        self.stalls = stalls  # {"t", "interest"} of each stall, the navigator's list
        self.forced = False  # the interest set was made so by a stall, not by step 4
        self._recent = deque()  # (t, velocity) over the last stall_time
        self._on_switch = on_switch

    @property
    def free_area(self) -> tuple:
        """I_free (x_m, x_M, y_m, y_M), normalized: the image shrunk by alpha (section 2.3.3),
        and by tighten_px more after each stall tightened on this set."""
        cam, law, rec = self.camera, self.params.law, self.params.recovery
        m = min(
            law.free_margin_px + self.tightened * rec.tighten_px,
            0.45 * min(cam.width, cam.height),
        )
        return (
            (m - cam.cx) / cam.fx,
            (cam.width - 1 - m - cam.cx) / cam.fx,
            (m - cam.cy) / cam.fy,
            (cam.height - 1 - m - cam.cy) / cam.fy,
        )

    def candidates(self, obs, counts) -> list:
        """Step 4's sets "for which some points are already visible": min_visible of them (and
        interest_share of the set) in view, and min_geometry_points with a position, tracked or
        transferred, for the homography to psi_{i+1} (a condition of qvs_nav's:
        docs/deviations.md)."""
        p = self.params.interest
        known = [int(placed(x).sum()) for x in obs.positions]
        return [
            i
            for i, c in enumerate(counts)
            if c >= max(p.min_visible, p.interest_share * len(self.path.sets[i]))
            and known[i] >= self.params.law.min_geometry_points
        ]

    def select(self, obs, counts, t) -> None:
        """Step 4: the furthest candidate becomes the interest set if it is further on."""
        candidates = self.candidates(obs, counts)
        if candidates and max(candidates) > self.index:
            self.switch(max(candidates), t)

    def fall_back(self, obs, counts, t) -> bool:
        """When the interest set has fewer than 3 usable points: step 4 over the sets before it
        (the furthest candidate); whether one was taken. Not after a stall made M_i the interest
        set: going back would undo the recovery."""
        earlier = [j for j in self.candidates(obs, counts) if j < self.index]
        if self.forced or not earlier:
            return False
        self.switch(max(earlier), t)
        return True

    def switch(self, index: int, t: float, forced: bool = False) -> None:
        """Make M_index the interest set (`forced`: by a stall, not by step 4)."""
        self.index = index
        self._on_switch()
        self.switches.append(t)
        self.tightened = 0
        self.forced = forced
        self._recent.clear()

    def watch_stall(self, v: np.ndarray, t: float) -> bool:
        """Whether the law stalled on the last set (the final IBVS takes over). A stall: the mean
        of the commands over stall_time under stall_speed, no new interest set meanwhile (it
        catches a slow creep into a local minimum and chattering in place alike). Recovery
        "advance" makes M_{i+1} the interest set; "tighten" first shrinks I_free by tighten_px
        at each stall, advancing after max_tightening stalls on one set."""
        p = self.params.recovery
        i = self.index
        self._recent.append((t, v))
        while self._recent and self._recent[0][0] < t - p.stall_time:
            self._recent.popleft()
        if t - self._recent[0][0] < 0.95 * p.stall_time:
            return False
        if np.linalg.norm(np.mean([w for _, w in self._recent], axis=0)) >= p.stall_speed:
            return False
        self.stalls.append({"t": t, "interest": i})
        self._recent.clear()
        if i + 1 >= self.path.N:
            return True
        if p.recovery == "advance" or self.tightened >= p.max_tightening:
            self.switch(i + 1, t, forced=True)
        else:
            self.tightened += 1
        return False
