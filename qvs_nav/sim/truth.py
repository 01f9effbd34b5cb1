"""Exact ground truth from the simulator: projections, occlusion, ray casting, plane
homographies."""

import numpy as np

from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.pose import invert, relative_motion
from qvs_nav.sim.scene import Scene

_EPS = 1e-9


def to_camera(pose: np.ndarray, points: np.ndarray) -> np.ndarray:
    """Scene-frame points (n, 3) in the frame of the camera at `pose`."""
    cam_T_scene = invert(pose)
    return np.asarray(points, float) @ cam_T_scene[:3, :3].T + cam_T_scene[:3, 3]


def project(camera: Camera, pose: np.ndarray, points: np.ndarray) -> tuple:
    """Exact pixel projections (n, 2) and depths (n,) of scene points seen from `pose`."""
    return camera.project(to_camera(pose, points))


def _plane_hits(plane, origins: np.ndarray, directions: np.ndarray) -> np.ndarray:
    """Ray parameter s of each ray's hit with the plane's parallelogram (inf where it misses)."""
    u = plane.corners[1] - plane.corners[0]
    v = plane.corners[3] - plane.corners[0]
    n = np.cross(u, v)
    denom = directions @ n
    G = np.array([[u @ u, u @ v], [u @ v, v @ v]])
    with np.errstate(divide="ignore", invalid="ignore"):
        s = ((plane.origin - origins) @ n) / denom
        hit = origins + s[:, None] * directions - plane.origin
        # coordinates of the hit in the (u, v) basis of the parallelogram
        a, b = np.linalg.solve(G, np.stack([hit @ u, hit @ v])).reshape(2, -1)
    inside = (np.abs(denom) > _EPS) & (a >= 0) & (a <= 1) & (b >= 0) & (b <= 1)
    return np.where(inside, s, np.inf)


def occluded(
    scene: Scene, pose: np.ndarray, points: np.ndarray, tolerance: float = 1e-6
) -> np.ndarray:
    """Mask of scene points hidden from the camera at `pose` by a plane between them and the
    camera."""
    points = np.asarray(points, float).reshape(-1, 3)
    centre = pose[:3, 3]
    directions = points - centre
    hidden = np.zeros(len(points), bool)
    for plane in scene.planes:
        s = _plane_hits(plane, np.broadcast_to(centre, points.shape), directions)
        hidden |= (s > tolerance) & (s < 1.0 - tolerance)
    return hidden


def visible(
    scene: Scene, camera: Camera, pose: np.ndarray, points: np.ndarray, margin: float = 0.0
) -> np.ndarray:
    """Mask of scene points in front of the camera, inside the image and not occluded."""
    pixels, depth = project(camera, pose, points)
    with np.errstate(invalid="ignore"):
        in_view = (depth > 0) & camera.in_image(np.nan_to_num(pixels, nan=-1.0), margin)
    return in_view & ~occluded(scene, pose, points)


def raycast(scene: Scene, camera: Camera, pose: np.ndarray, pixels: np.ndarray) -> tuple:
    """Scene point seen at each pixel (n, 3; NaN where the ray hits nothing) and the plane index
    (-1)."""
    rays_cam = np.column_stack([camera.to_normalized(pixels), np.ones(len(pixels))])
    directions = rays_cam @ pose[:3, :3].T
    origins = np.broadcast_to(pose[:3, 3], directions.shape)
    s_all = np.stack([_plane_hits(p, origins, directions) for p in scene.planes])
    s_all[s_all <= 0] = np.inf
    index = np.argmin(s_all, axis=0)
    s = s_all[index, np.arange(len(pixels))]
    points = origins + s[:, None] * directions
    missed = ~np.isfinite(s)
    points[missed] = np.nan
    index[missed] = -1
    return points, index


def single_surface(
    scene: Scene, camera: Camera, pose: np.ndarray, pixels: np.ndarray, radius: int = 5
) -> tuple:
    """(the scene point seen at each pixel (n, 3), whether it is the image of one surface point):
    the ray hits a plane, the pixels `radius` px around it see that plane too (not a depth edge:
    a silhouette, a T-junction), and it is over 25 px from a free point's mark (a sprite). A
    corner there has no single 3-D point to be tracked against."""
    X, index = raycast(scene, camera, pose, pixels)
    keep = index >= 0
    for dx in (-radius, 0, radius):
        for dy in (-radius, 0, radius):
            keep &= raycast(scene, camera, pose, pixels + [dx, dy])[1] == index
    if len(scene.points):
        sprites, _ = project(camera, pose, scene.points)
        keep &= np.min(np.linalg.norm(pixels[:, None] - sprites[None], axis=2), axis=1) > 25
    return X, keep


def plane_in_camera(plane, pose: np.ndarray) -> tuple:
    """(n, d) of a scene plane in a camera frame: n^T X = d for its points, with d > 0."""
    cam = to_camera(pose, plane.corners)
    n = np.cross(cam[1] - cam[0], cam[3] - cam[0])
    n /= np.linalg.norm(n)
    d = n @ cam[0]
    return (n, d) if d > 0 else (-n, -d)


def plane_homography(camera: Camera, plane, pose1: np.ndarray, pose2: np.ndarray) -> np.ndarray:
    """Exact pixel homography 2Hp1 = K (R + t n^T / d) K^-1 induced by a plane (eq. 2)."""
    R, t = relative_motion(pose1, pose2)
    n, d = plane_in_camera(plane, pose1)
    H = camera.K @ (R + np.outer(t, n) / d) @ camera.K_inv
    return H / H[2, 2]


def sample_surface_points(scene: Scene, count: int, rng, planes=None) -> np.ndarray:
    """`count` random scene points on the given planes (all by default), uniform in each
    parallelogram."""
    planes = list(range(len(scene.planes)) if planes is None else planes)
    chosen = rng.choice(planes, count)
    a, b = rng.random((2, count))
    corners = np.array([scene.planes[i].corners for i in chosen])
    return (
        corners[:, 0]
        + a[:, None] * (corners[:, 1] - corners[:, 0])
        + b[:, None] * (corners[:, 3] - corners[:, 0])
    )
