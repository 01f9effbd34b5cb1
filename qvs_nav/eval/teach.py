"""Teaching in the simulator: the robot driven along a scene's teach trajectory, its images
made into a visual memory (and, optionally, recorded into a bag as the live camera would)."""

from dataclasses import replace
from pathlib import Path

from tqdm import tqdm

from qvs_nav.core.errors import QvsNavError
from qvs_nav.core.geometry.pose import between, pose_to_vector
from qvs_nav.core.memory import parallel
from qvs_nav.core.memory.build import BuildParams, build_memory_dir
from qvs_nav.core.memory.keyframes import linked_poses
from qvs_nav.resources import scene_path
from qvs_nav.sim.renderer import Renderer
from qvs_nav.sim.scene import load_scene


def progress_bars(enabled: bool):
    """The `progress` callable of build_memory: a tqdm bar per stage (its desc given by the
    stage)."""
    return lambda iterable, **kw: tqdm(
        iterable, leave=False, disable=not enabled, mininterval=0.5, **kw
    )


def _route(scene_name: str, trajectory: str) -> tuple:
    """(scene, teach trajectory): the named one, or the scene's first."""
    scene = load_scene(scene_path(scene_name))
    if not scene.trajectories:
        raise QvsNavError(f"scene {scene.name} ({scene.source}) defines no teach trajectory")
    name = trajectory or next(iter(scene.trajectories))
    if name not in scene.trajectories:
        raise QvsNavError(
            f"scene {scene.name} has no trajectory {name!r}; it has "
            f"{', '.join(scene.trajectories)}"
        )
    return scene, scene.trajectories[name]


def teach(
    scene_name: str,
    trajectory: str,
    out: Path,
    params: BuildParams,
    progress: bool = True,
    mapper=parallel.serial,
):
    """Drive the simulated robot along a teach trajectory of the scene and build the memory in
    `out` (its pairs verified by `mapper`, core/memory/parallel.py).

    `params.verification` None takes the trajectory's."""
    scene, route = _route(scene_name, trajectory)
    params = replace(params, verification=params.verification or route.verification)
    return teach_poses(scene, route.poses(), out, params, progress, mapper)


def teach_scenario(
    scenario, out: Path, params: BuildParams, progress: bool = True, mapper=parallel.serial
):
    """The memory of a scenario: taught along its route when it has one, else along its scene's
    first teach trajectory."""
    if not scenario.routed:
        return teach(scenario.scene, None, out, params, progress, mapper)
    params = replace(params, verification=params.verification or scenario.verification)
    scene = load_scene(scene_path(scenario.scene))
    return teach_poses(scene, scenario.path, out, params, progress, mapper)


def teach_poses(
    scene,
    poses: list,
    out: Path,
    params: BuildParams,
    progress: bool = True,
    mapper=parallel.serial,
):
    """A memory of the scene's views at `poses`, with views added where consecutive ones share
    no edge (linked_poses), built into `out`."""
    views = linked_poses(poses, Renderer(scene).render, params, scene.camera)
    frames = ((image, float(i), pose_to_vector(p)) for i, (p, image) in enumerate(views))
    return build_memory_dir(
        out,
        tqdm(frames, total=len(views), desc="teach", leave=False, disable=not progress),
        scene.camera,
        params,
        progress_bars(progress),
        mapper,
    )


def record_teach_bag(
    scene_name: str,
    trajectory: str,
    bag: Path,
    step: int = 5,
    rate: float = 10.0,
    progress: bool = True,
) -> int:
    """The teach run as a video in a bag: the frames sim_camera_robot would publish while the robot
    moves along the trajectory, `step` of them from each memory image's pose to the next, `rate`
    frames per second of simulated time, with /clock, camera_info and the true pose. Every
    `step`-th frame is a memory image of the live teach: `memory build --bag --every-s step/rate`
    builds the same memory. Returns the frame count."""
    from rosgraph_msgs.msg import Clock

    from qvs_nav.ros.bags import BagWriter, navigation_topics
    from qvs_nav.ros.convert import camera_info_message, image_message, pose_message, to_time

    scene, route = _route(scene_name, trajectory)
    taught = route.poses()
    poses = [taught[0]] + [
        b if j == step else between(a, b, j / step)
        for a, b in zip(taught[:-1], taught[1:])
        for j in range(1, step + 1)
    ]
    topics = {
        t: navigation_topics()[t]
        for t in ("/clock", "/camera/image_raw", "/camera/camera_info", "/ground_truth/pose")
    }
    writer = BagWriter(
        bag,
        topics,
        custom={
            "scene": scene.name,
            "trajectory": route.name,
            "spacing": route.spacing,
            "memory_every_s": step / rate,
            "made_by": f"qvs-nav teach --scene {scene_name} --bag {bag} --bag-step {step}",
        },
    )
    renderer = Renderer(scene)
    try:
        for k, pose in enumerate(tqdm(poses, desc="teach bag", leave=False, disable=not progress)):
            t, time_ns = k / rate, int(round(k / rate * 1e9))
            writer.write("/clock", time_ns, Clock(clock=to_time(t)))
            writer.write(
                "/camera/camera_info", time_ns, camera_info_message(scene.camera, t, "camera")
            )
            writer.write(
                "/camera/image_raw", time_ns, image_message(renderer.render(pose), t, "camera")
            )
            writer.write("/ground_truth/pose", time_ns, pose_message(pose, t, "scene"))
    finally:
        writer.close()
    return len(poses)
