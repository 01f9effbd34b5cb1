"""The image path a run follows and how the robot sees it: with `ideal` features the exact
projections of the path's 3-D points (as the paper's own simulations: M_i holds the points
visible in both psi_i and psi_{i+1}, and a point is visible when it projects inside the image,
in front of the camera and is not occluded); with `tracked` features rendered pixels, detection
and matching on the path images, KLT tracking and transfer in the loop (tracked.py). A route
also re-plans from the current view when tracking is lost."""

from dataclasses import dataclass, replace

import numpy as np

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.pose import pose_from_vector
from qvs_nav.core.memory.planning import plan
from qvs_nav.core.memory.visual_memory import VisualMemory
from qvs_nav.core.path import ImagePath, MatchedSet
from qvs_nav.core.perception import features as feature_detection
from qvs_nav.core.perception.observation import Observation
from qvs_nav.core.perception.observer import TrackedObserver
from qvs_nav.eval.scenarios import Scenario
from qvs_nav.eval.tracked import MIN_MATCHES, rendered_path
from qvs_nav.sim import truth
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import Scene
from qvs_nav.sim.simulator import Frame


@dataclass
class RunSettings:
    dt: float = 0.05  # s per iteration
    max_iterations: int = 3000
    points: int = 4000  # 3-D points sampled on the scene's planes (ideal features)
    max_per_set: int = 60  # points kept in each M_i (ideal or tracked; a planar memory's plan)
    max_per_parallax_set: int = (
        120  # points kept in each M_i of a non-planar memory's plan (planning.plan)
    )
    margin_px: float = 10.0  # a point of M_i is inside both path images by this much
    seed: int = 1


def ideal_path(scene: Scene, camera: Camera, poses: list, settings: RunSettings) -> tuple:
    """M_0..M_{N-1} from exact projections of 3-D points sampled on the scene (and its free
    points)."""
    rng = np.random.default_rng(settings.seed)
    X = np.vstack([truth.sample_surface_points(scene, settings.points, rng), scene.points])
    seen = [truth.visible(scene, camera, p, X, margin=settings.margin_px) for p in poses]
    sets = []
    for i in range(len(poses) - 1):
        ids = np.flatnonzero(seen[i] & seen[i + 1])
        if len(ids) > settings.max_per_set:
            ids = np.sort(rng.choice(ids, settings.max_per_set, replace=False))
        project = lambda pose: camera.to_normalized(truth.project(camera, pose, X[ids])[0])
        sets.append(MatchedSet(ids, project(poses[i]), project(poses[i + 1])))
    return ImagePath(sets, list(poses)), X


def ideal_observation(
    scene: Scene, camera: Camera, pose: np.ndarray, path: ImagePath, X: np.ndarray
) -> Observation:
    positions, visible = [], []
    for S in path.sets:
        Xs = X[S.ids]
        pixels, depth = truth.project(camera, pose, Xs)
        front = depth > 1e-6
        normalized = np.where(front[:, None], camera.to_normalized(np.nan_to_num(pixels)), np.nan)
        positions.append(normalized)
        visible.append(truth.visible(scene, camera, pose, Xs))
    return Observation(positions, visible)


def planned_route(
    scenario: Scenario,
    memory: VisualMemory,
    renderer: Renderer,
    settings: RunSettings,
    start_image: np.ndarray = None,
) -> tuple:
    """(poses, PlannedPath, images): the path the memory plans from the scenario's start view (or
    `start_image`) to its goal view (psi_N of the scenario), instead of the scenario's own path."""
    goal = scenario.path[-1]
    start_image = renderer.render(scenario.start) if start_image is None else start_image
    goal_image = renderer.render(goal)
    planned = plan(
        memory,
        start_image,
        goal_image,
        max_per_set=settings.max_per_set,
        seed=settings.seed,
        max_per_parallax_set=settings.max_per_parallax_set,
    )
    taught = planned.path.poses[1:-1]
    if any(p is None for p in taught):
        raise QvsNavError(
            "the memory has images without a taught pose; a simulated run needs them all"
        )
    poses = [scenario.start] + [pose_from_vector(p) for p in taught] + [goal]
    planned.path.poses = poses
    images = [start_image] + [memory.image(v) for v in planned.nodes[1:-1]] + [goal_image]
    return poses, planned, images


class Route:
    """The image path being followed and how a frame becomes an Observation (ideal or tracked).

    The path is the scenario's (psi_0 the start view), or the one `memory` plans. `replan`
    restarts it from the current view, as the path_planner node does after tracking is lost:
    in a memory, a new plan from the current image to the goal image; on the scenario's path,
    the current view followed by the furthest path image psi_j it shares at least MIN_MATCHES
    verified matches with (ideal features: common points in view), then psi_{j+1}..psi_N.
    """

    def __init__(
        self,
        scenario: Scenario,
        scene: Scene,
        settings: RunSettings,
        features: str,
        memory: VisualMemory = None,
        renderer: Renderer = None,
    ):
        if features not in ("ideal", "tracked"):
            raise ValueError(f"features must be 'ideal' or 'tracked', got {features!r}")
        self.scenario, self.scene, self.settings, self.features, self.memory = (
            scenario,
            scene,
            settings,
            features,
            memory,
        )
        self.renderer = renderer or Renderer(scene)
        if memory is not None:
            poses, planned, images = planned_route(scenario, memory, self.renderer, settings)
            self._use(poses, images, planned.path, planned.models)
        else:
            poses = [scenario.start] + list(scenario.path)
            self._use(
                poses, [self.renderer.render(p) for p in poses] if features == "tracked" else None
            )
        self.taught = list(self.poses)

    def _use(self, poses, images, path: ImagePath = None, models=None):
        """Follow psi_0..psi_N at `poses` (their images for tracked features; path and models
        when already matched)."""
        self.poses, self.images = poses, images
        if self.features == "ideal":
            self.path, self.X = ideal_path(self.scene, self.scene.camera, poses, self.settings)
            return
        if path is None:
            path, models = rendered_path(
                images,
                self.scene.camera,
                self.scenario.verification,
                max_per_set=self.settings.max_per_set,
                seed=self.settings.seed,
            )
            path.poses = poses
        self.path = path
        self.tracked = TrackedObserver(path, models, self.scene.camera, images)

    def observe(self, frame: Frame) -> Observation:
        if self.features == "ideal":
            return ideal_observation(self.scene, self.scene.camera, frame.pose, self.path, self.X)
        return self.tracked.observe(frame.image, defer=True)

    def prepare_next(self) -> None:
        """With tracked features, what prepares the next frame's tracking (the entering points'
        registration, the search for sets) runs on the worker thread while the simulator renders
        that frame (TrackedObserver.prepare_in_background); the run is the same."""
        if self.features == "tracked":
            self.tracked.prepare_in_background()

    def replan(self, frame: Frame) -> str:
        """Restart the path from this frame's view; '' when done, else why it failed."""
        try:
            if self.memory is not None:
                here = replace(self.scenario, start=frame.pose)
                poses, planned, images = planned_route(
                    here, self.memory, self.renderer, self.settings, frame.image
                )
                self._use(poses, images, planned.path, planned.models)
                return ""
            j = self._relocalize(frame)
            if j is None:
                return "the current view shares too few points with every path image"
            self._use(
                [frame.pose] + self.poses[j:],
                None if self.images is None else [frame.image] + self.images[j:],
            )
            return ""
        except QvsNavError as error:
            return str(error)

    def _relocalize(self, frame: Frame):
        """The index in self.poses of the path image psi_1..psi_N the current view shares the
        most with (the furthest of equals), if at least MIN_MATCHES: qualitative localization,
        as the memory's (planning.localize). Not the furthest image that shares MIN_MATCHES,
        which can be the goal image from afar: one wide-baseline set for the whole approach."""
        camera = self.scene.camera
        if self.features == "ideal":
            X = self.X
            here = truth.visible(self.scene, camera, frame.pose, X, margin=self.settings.margin_px)
            shares = lambda j: int(
                (
                    here
                    & truth.visible(
                        self.scene,
                        camera,
                        self.poses[j],
                        X,
                        margin=self.settings.margin_px,
                    )
                ).sum()
            )
        else:
            lens = self.scene.camera
            found = feature_detection.detect(frame.image, lens)
            shares = lambda j: len(
                feature_detection.match_and_verify(
                    found,
                    feature_detection.detect(self.images[j], lens),
                    self.scenario.verification,
                )[0]
            )
        counts = [shares(j) for j in range(1, len(self.poses))]
        best = len(counts) - int(np.argmax(counts[::-1]))
        return best if counts[best - 1] >= MIN_MATCHES else None
