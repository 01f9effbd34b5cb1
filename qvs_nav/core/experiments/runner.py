"""Closed-loop runs: the navigator drives the simulated robot along an image path.

`ideal` features are the exact projections of the path's 3-D points, as in the paper's own
simulations: M_i holds the points visible in both psi_i and psi_{i+1}, and at each iteration a
point counts as visible when it projects inside the image, in front of the camera and is not
occluded. `tracked` features come from rendered pixels: detection and matching on the path
images, KLT tracking and transfer in the loop (tracked.py).
"""
from dataclasses import dataclass, field

import numpy as np

from ..camera import Camera
from ..control.navigator import ControlParams, Navigator, Observation
from ..path import ImagePath, MatchedSet
from ..errors import QvsNavError
from ..memory.planning import plan
from ..memory.visual_memory import VisualMemory
from ..pose import pose_from_vector, pose_to_vector, relative_motion
from ..rotation import angle_between_rotations_deg
from ..sim import truth
from ..sim.robot import dof_mask, integrate
from ..sim.renderer import Renderer
from ..sim.scene import Scene
from .scenarios import Scenario
from ..observation import TrackedObserver
from .tracked import rendered_path


@dataclass
class RunSettings:
    dt: float = 0.05                # s per iteration
    max_iterations: int = 3000
    points: int = 4000              # 3-D points sampled on the scene's planes (ideal features)
    max_per_set: int = 60           # points kept in each M_i (ideal or tracked)
    margin_px: float = 10.0         # a point of M_i is inside both path images by this much
    seed: int = 1


@dataclass
class RunResult:
    success: bool
    iterations: int
    path_length: float
    final_translation_error: float
    final_rotation_error_deg: float
    min_visible_points: int
    interest_set_switches: list
    stalls: list
    method: str
    scenario: str
    features: str
    end_state: str
    trajectory: list = field(default_factory=list)
    path_poses: list = field(default_factory=list)

    def summary(self) -> dict:
        return {k: v for k, v in self.__dict__.items() if k not in ("trajectory", "path_poses")}


def ideal_path(scene: Scene, camera: Camera, poses: list, settings: RunSettings) -> tuple:
    """M_0..M_{N-1} from exact projections of 3-D points sampled on the scene (and its free points)."""
    rng = np.random.default_rng(settings.seed)
    X = np.vstack([truth.sample_surface_points(scene, settings.points, rng), scene.points])
    seen = [truth.visible(scene, camera, p, X, margin=settings.margin_px) for p in poses]
    sets = []
    for i in range(len(poses) - 1):
        ids = np.flatnonzero(seen[i] & seen[i + 1])
        if len(ids) > settings.max_per_set:
            ids = np.sort(rng.choice(ids, settings.max_per_set, replace=False))
        project = lambda pose: camera.to_normalized(truth.project(camera, pose, X[ids])[0])  # noqa: E731
        sets.append(MatchedSet(ids, project(poses[i]), project(poses[i + 1])))
    return ImagePath(sets, list(poses)), X


def ideal_observation(scene: Scene, camera: Camera, pose: np.ndarray, path: ImagePath, X: np.ndarray) -> Observation:
    positions, visible = [], []
    for S in path.sets:
        Xs = X[S.ids]
        pixels, depth = truth.project(camera, pose, Xs)
        front = depth > 1e-6
        normalized = np.where(front[:, None], camera.to_normalized(np.nan_to_num(pixels)), np.nan)
        positions.append(normalized)
        visible.append(truth.visible(scene, camera, pose, Xs))
    return Observation(positions, visible)


def planned_route(scenario: Scenario, memory: VisualMemory, renderer: Renderer, settings: RunSettings) -> tuple:
    """(poses, PlannedPath, images): the path the memory plans from the scenario's start view to
    its goal view (psi_N of the scenario), instead of the scenario's own path images."""
    goal = scenario.path[-1]
    start_image, goal_image = renderer.render(scenario.start), renderer.render(goal)
    planned = plan(memory, start_image, goal_image, max_per_set=settings.max_per_set, seed=settings.seed)
    taught = planned.path.poses[1:-1]
    if any(p is None for p in taught):
        raise QvsNavError("the memory has images without a taught pose; a simulated run needs them all")
    poses = [scenario.start] + [pose_from_vector(p) for p in taught] + [goal]
    planned.path.poses = poses
    images = [start_image] + [memory.image(v) for v in planned.nodes[1:-1]] + [goal_image]
    return poses, planned, images


def observer(scenario: Scenario, scene: Scene, settings: RunSettings, features: str, memory: VisualMemory = None) -> tuple:
    """(poses, ImagePath, observe(pose) -> Observation) for the chosen feature mode; the path is
    the scenario's, or the one planned in `memory`."""
    if features not in ("ideal", "tracked"):
        raise ValueError(f"features must be 'ideal' or 'tracked', got {features!r}")
    camera = scene.camera
    renderer = Renderer(scene)
    if memory is not None:
        poses, planned, images = planned_route(scenario, memory, renderer, settings)
    else:
        poses = [scenario.start] + list(scenario.path)
    if features == "ideal":
        path, X = ideal_path(scene, camera, poses, settings)
        return poses, path, lambda pose: ideal_observation(scene, camera, pose, path, X)
    if memory is not None:
        path, models = planned.path, planned.models
    else:
        images = [renderer.render(p) for p in poses]
        path, models = rendered_path(images, camera, scenario.verification, max_per_set=settings.max_per_set,
                                     seed=settings.seed)
        path.poses = poses
    tracked = TrackedObserver(path, models, camera, images)
    return poses, path, lambda pose: tracked.observe(renderer.render(pose))


def run(scenario: Scenario, scene: Scene, params: ControlParams, settings: RunSettings = None,
        progress=None, features: str = "ideal", memory: VisualMemory = None) -> RunResult:
    """Drive the robot from psi_0 along the scenario's path (or the path planned in `memory`)
    until done, lost or out of iterations."""
    settings = settings or RunSettings()
    camera = scene.camera
    poses, path, observe = observer(scenario, scene, settings, features, memory)
    navigator = Navigator(path, camera, dof_mask(scenario.kinematics), params)
    pose = scenario.start.copy()
    trajectory, length, min_visible, state = [], 0.0, None, "running"
    for iteration in range(settings.max_iterations):
        t = iteration * settings.dt
        trajectory.append([t, *pose_to_vector(pose)])
        command = navigator.step(observe(pose), t)
        state = command.state
        min_visible = command.visible if min_visible is None else min(min_visible, command.visible)
        if progress:
            progress(iteration, command)
        if state in ("done", "lost"):
            break
        new_pose = integrate(pose, command.velocity, settings.dt, scenario.kinematics)
        length += float(np.linalg.norm(new_pose[:3, 3] - pose[:3, 3]))
        pose = new_pose
    R, t = relative_motion(pose, poses[-1])
    return RunResult(
        success=state == "done", iterations=len(trajectory), path_length=length,
        final_translation_error=float(np.linalg.norm(pose[:3, 3] - poses[-1][:3, 3])),
        final_rotation_error_deg=angle_between_rotations_deg(pose[:3, :3], poses[-1][:3, :3]),
        min_visible_points=int(min_visible or 0), interest_set_switches=[round(s / settings.dt) for s in navigator.switches],
        stalls=navigator.stalls, method=params.method, scenario=scenario.name, features=features, end_state=state,
        trajectory=trajectory, path_poses=[pose_to_vector(p).tolist() for p in poses],
    )
