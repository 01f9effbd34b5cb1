"""`qvs-nav render`: one view of a scene to an image file."""

from pathlib import Path

from qvs_nav.cli.common import pose_argument
from qvs_nav.core.errors import QvsNavError


def add_parser(sub) -> None:
    render = sub.add_parser("render", help="render a view of a scene to an image file")
    render.add_argument(
        "--scene", default="planar", help="scene name (config/scenes) or YAML path"
    )
    render.add_argument(
        "--pose",
        type=pose_argument,
        default="0 0 -1 0 0 0",
        help="camera pose 'tx ty tz rx ry rz' in the scene frame (theta-u, radians)",
    )
    render.add_argument("--out", type=Path, default=Path("out/render.png"))
    render.add_argument(
        "--gray", action="store_true", help="render mono8 as the navigation camera does"
    )
    render.add_argument("--gain", type=float, default=1.0, help="illumination gain")
    render.add_argument(
        "--noise", type=float, default=0.0, help="Gaussian pixel noise sigma, grey levels"
    )
    render.set_defaults(run=run)


def run(args) -> int:
    import cv2

    from qvs_nav.resources import scene_path
    from qvs_nav.sim.renderer import Renderer
    from qvs_nav.sim.scene import load_scene

    scene = load_scene(scene_path(args.scene))
    image = Renderer(scene, color=not args.gray).render(
        args.pose, gain=args.gain, noise_sigma=args.noise
    )
    args.out.parent.mkdir(parents=True, exist_ok=True)
    if not cv2.imwrite(str(args.out), image):
        raise QvsNavError(
            f"cannot write {args.out} (unknown image extension or unwritable folder)"
        )
    print(f"wrote {args.out} ({image.shape[1]}x{image.shape[0]}, scene {scene.name})")
    return 0
