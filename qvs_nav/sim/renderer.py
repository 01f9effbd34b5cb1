"""Render a scene: each visible plane warped into the camera by one homography, far to near,
with a depth test (a plane's inverse depth is affine in the pixel coordinates).

A plane's texture pixel (s, t) is the scene point X = c0 + s a_u + t a_v, so its image is
p ~ K [R^T a_u, R^T a_v, R^T (c0 - c)] (s, t, 1): a homography whatever the pose. Only the part
of the plane in front of the camera is drawn: the plane's polygon is clipped against the near
plane z = NEAR in the camera frame, and the warped texture is copied inside that polygon only.
Textures are sampled from a mip level matched to their footprint, so distant planes do not alias.
A camera with lens distortion is rendered as a pinhole view on a canvas large enough for the
lens's field, then resampled at each raw pixel's ideal position (cv2.remap).
"""

import math
from dataclasses import dataclass

import cv2
import numpy as np

from qvs_nav.core.errors import DegenerateInputError
from qvs_nav.core.geometry.camera import Camera
from qvs_nav.core.geometry.pose import invert
from qvs_nav.sim.scene import Scene
from qvs_nav.sim.textures import mip_pyramid

NEAR = 0.02
EDGE_ON_M = 1e-9  # a camera this near a plane's plane sees it edge-on: the plane is not drawn
DEPTH_TOLERANCE = 0.01  # a surface nearer by this share of its depth hides what is behind it
_SUBPIXEL_BITS = 4
_SUBPIXEL = float(1 << _SUBPIXEL_BITS)


def _canvas(camera: Camera) -> tuple:
    """(the pinhole camera drawn, the raw image's maps into it or None). A distorted camera's
    canvas has its focal lengths and the size of the box its raw pixels undistort into; the
    maps give each raw pixel its position on the canvas."""
    if not camera.distorted:
        return camera, None
    u, v = np.meshgrid(np.arange(camera.width, dtype=float), np.arange(camera.height, dtype=float))
    ideal = camera.undistort_pixels(np.column_stack([u.ravel(), v.ravel()]))
    low = np.floor(ideal.min(axis=0)) - 2.0
    size = np.ceil(ideal.max(axis=0) - low).astype(int) + 3
    cx, cy = (float(v) for v in (camera.cx, camera.cy) - low)
    canvas = Camera(camera.fx, camera.fy, cx, cy, *size.tolist())
    maps = (ideal - low).astype(np.float32).reshape(camera.height, camera.width, 2)
    return canvas, maps


def clip_polygon_near(points: np.ndarray, near: float = NEAR) -> np.ndarray:
    """Sutherland-Hodgman clip of a camera-frame polygon (n, 3) to the half-space z >= near
    (the polygon itself when no vertex is behind that plane)."""
    if np.all(points[:, 2] >= near):
        return points
    out = []
    n = len(points)
    for i in range(n):
        a, b = points[i], points[(i + 1) % n]
        a_in, b_in = a[2] >= near, b[2] >= near
        if a_in:
            out.append(a)
        if a_in != b_in:
            s = (near - a[2]) / (b[2] - a[2])
            out.append(a + s * (b - a))
    return np.array(out).reshape(-1, 3)


def _composite(roi: np.ndarray, warped: np.ndarray, alpha: np.ndarray) -> None:
    """roi <- colour * a + roi * (1 - a), with a = alpha / 255 and colour the warped layer's
    channels but the last (painter's compositing, in place). The weights are made in float32
    by one ufunc each, without a float32 copy of the alpha first (the same values)."""
    colour = (
        cv2.extractChannel(warped, 0) if roi.ndim == 2 else np.ascontiguousarray(warped[..., :-1])
    )
    a = np.multiply(alpha, np.float32(1.0 / 255.0), dtype=np.float32)
    roi[...] = cv2.blendLinear(
        colour, np.ascontiguousarray(roi), a, np.subtract(np.float32(1.0), a)
    )


def _in_front(layer, alpha: np.ndarray, drawn: np.ndarray) -> np.ndarray:
    """The layer's coverage without the pixels where a surface drawn before is nearer by more
    than DEPTH_TOLERANCE (a depth test: layers come far to near by their mean
    depth, which a large floor under a box gets wrong); `drawn` (1/Z, 0 where nothing is) takes
    the layer's inverse depth where it now covers the pixel by half or more."""
    front = layer.inverse_depths()
    # the rim too: a hidden plane's anti-aliased edge must not show through as a thin line; a
    # rim over the face it meets (a box's side over its front) is within the tolerance there
    hidden = (drawn > front * (1.0 + DEPTH_TOLERANCE)) & (alpha > 0)
    if hidden.any():
        alpha = np.where(hidden, 0, alpha).astype(alpha.dtype)
    covered = alpha >= 128
    drawn[covered] = front[covered]
    return alpha


class _Culling:
    """Which planes can show in a view, for all planes at once: those the camera sees from a
    side it can (not edge-on: their homography is singular; not the back of a one-sided face),
    and whose corners are not all beyond one bound of the view's frustum. The bounds, in the
    camera frame (X, Y, Z), are the near plane Z = NEAR and the four planes through the centre
    and the image's sides moved out by MARGIN_PX (u = -MARGIN_PX is fx X + (cx + MARGIN_PX) Z =
    0): a convex polygon whose corners are all beyond one of them covers no pixel of the image,
    not even by its anti-aliased rim, so culling it changes no pixel."""

    MARGIN_PX = 2.0

    def __init__(self, planes, camera: Camera):
        self.corners = np.array([p.corners for p in planes]).reshape(-1, 4, 3)
        self.origins = np.array([p.origin for p in planes]).reshape(-1, 3)
        self.normals = np.array([p.normal for p in planes]).reshape(-1, 3)
        self.two_sided = np.array([p.two_sided for p in planes], bool)
        m, fx, fy, cx, cy = self.MARGIN_PX, camera.fx, camera.fy, camera.cx, camera.cy
        w, h = camera.width, camera.height
        # rows (a, b, c): a corner is beyond the bound where a X + b Y + c Z < 0
        self.bounds = np.array(
            [
                [0.0, 0.0, 1.0],  # Z >= NEAR, tested on its own
                [fx, 0.0, cx + m],  # u >= -m
                [-fx, 0.0, w - 1.0 + m - cx],  # u <= w - 1 + m
                [0.0, fy, cy + m],  # v >= -m
                [0.0, -fy, h - 1.0 + m - cy],  # v <= h - 1 + m
            ]
        )

    def candidates(self, R: np.ndarray, t: np.ndarray):
        """(index, its corners in the camera frame (4, 3)) of each plane that can show."""
        centre = -R.T @ t
        side = np.einsum("ij,ij->i", self.normals, centre - self.origins)
        seen = np.where(self.two_sided, np.abs(side), side) > EDGE_ON_M
        index = np.flatnonzero(seen)
        camera_corners = self.corners[index] @ R.T + t  # (k, 4, 3)
        beyond = camera_corners @ self.bounds.T  # (k, 4, 5)
        beyond[:, :, 0] -= NEAR
        shows = ~(beyond < 0).all(axis=1).any(axis=1)
        return zip(index[shows].tolist(), camera_corners[shows])


@dataclass
class _Layer:
    """One plane or point to draw: its texture (the mip level's) warped by H (texture level 0 ->
    image) inside its image polygon, within the box (rows, columns) of the image."""

    depth: float
    texture: np.ndarray
    H: np.ndarray
    level: int
    polygon: np.ndarray
    clipped: bool
    rows: slice
    columns: slice
    inverse_depth: tuple = (0.0, 0.0, 0.0)  # (a, b, c): 1/Z = a u + b v + c at pixel (u, v)

    def inverse_depths(self) -> np.ndarray:
        """1/Z of the layer's surface at each pixel of its box (float32): a plane's is affine in
        the pixel coordinates, a point sprite's constant."""
        a, b, c = self.inverse_depth
        u = np.arange(self.columns.start, self.columns.stop, dtype=np.float32)
        v = np.arange(self.rows.start, self.rows.stop, dtype=np.float32)
        return np.float32(b) * v[:, None] + (np.float32(a) * u + np.float32(c))[None, :]


class Renderer:
    """Draws a Scene as seen from a camera pose (scene_T_camera), grey (mono8) or BGR."""

    def __init__(
        self, scene: Scene, camera: Camera = None, color: bool = False, blur_sigma: float = 0.7
    ):
        self.scene = scene
        self.blur_sigma = blur_sigma
        self.camera = camera or scene.camera
        self.color = color
        self._pyramids = [mip_pyramid(self._with_alpha(p.texture)) for p in scene.planes]
        self._canvas, self._lens = _canvas(self.camera)  # what is drawn; its raw pixels' maps
        self._K = self._canvas.K
        # what _plane_layer needs of each plane, computed once: origin, texel axes, unit normal
        self._planes = [(p.origin, p.axis_u, p.axis_v, p.normal) for p in scene.planes]
        self._cull = _Culling(scene.planes, self._canvas)
        self._checker = self._point_sprite()

    def _with_alpha(self, bgr: np.ndarray) -> np.ndarray:
        """Texture in the render's colour space plus an opaque alpha channel, four channels either
        way: OpenCV's bilinear warp has vector code for 1, 3 and 4 channels, not 2 (grey +
        alpha), and gives the same values faster with the grey level three times (20 %)."""
        colour = (
            bgr
            if self.color
            else cv2.cvtColor(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
        )
        return np.dstack([colour, np.full(bgr.shape[:2], 255, np.uint8)])

    def _point_sprite(self) -> np.ndarray:
        """A 2x2 checker, the mark drawn at each free 3-D point: its centre is an X-corner."""
        sprite = np.full((64, 64), 235, np.uint8)
        sprite[:32, :32] = 20
        sprite[32:, 32:] = 20
        return self._with_alpha(cv2.cvtColor(sprite, cv2.COLOR_GRAY2BGR))

    def render(
        self, pose: np.ndarray, gain: float = 1.0, noise_sigma: float = 0.0, rng=None
    ) -> np.ndarray:
        """The image seen from `pose`; optional illumination gain and Gaussian pixel noise (grey
        levels)."""
        pose = np.asarray(pose, float)
        if pose.shape != (4, 4) or not np.all(np.isfinite(pose)):
            raise DegenerateInputError(f"a camera pose must be a finite 4x4 matrix, got {pose}")
        cam = self._canvas
        shape = cam.shape + ((3,) if self.color else ())
        image = np.full(shape, self.scene.background, np.uint8)
        drawn = np.zeros(cam.shape, np.float32)  # 1/Z of the surface drawn at each pixel (0: none)
        layers = sorted(self._layers(invert(pose)), key=lambda layer: -layer.depth)
        for layer in layers:
            warped = self._warp(layer)
            alpha = self._coverage(layer, cv2.extractChannel(warped, 3))
            alpha = _in_front(layer, alpha, drawn[layer.rows, layer.columns])
            _composite(image[layer.rows, layer.columns], warped, alpha)
        if self.blur_sigma > 0:
            cv2.GaussianBlur(image, (0, 0), self.blur_sigma, dst=image)
        if self._lens is not None:
            image = cv2.remap(image, self._lens, None, cv2.INTER_LINEAR)
        if gain != 1.0 or noise_sigma > 0.0:
            out = image.astype(np.float32) * gain
            if noise_sigma > 0.0:
                rng = rng if rng is not None else np.random.default_rng()
                out += rng.normal(0.0, noise_sigma, out.shape).astype(np.float32)
            image = np.clip(out + 0.5, 0, 255).astype(np.uint8)
        return image

    def _layers(self, cam_T_scene: np.ndarray):
        """A _Layer for each plane and point in front of the camera whose footprint meets the
        image."""
        R, t = cam_T_scene[:3, :3], cam_T_scene[:3, 3]
        for index, camera_corners in self._cull.candidates(R, t):
            polygon = clip_polygon_near(camera_corners)
            if len(polygon) >= 3:
                layer = self._plane_layer(
                    index, R, t, polygon, bool(np.any(camera_corners[:, 2] < NEAR))
                )
                if layer is not None:
                    yield layer
        for point in self.scene.points:
            Xc = R @ point + t
            if Xc[2] > NEAR:
                layer = self._point_layer(Xc)
                if layer is not None:
                    yield layer

    def _plane_layer(self, index, R, t, polygon, clipped):
        origin, axis_u, axis_v, plane_normal = self._planes[index]
        image_polygon = self._canvas.project(polygon)[0]
        box = self._box(image_polygon)
        if box is None:
            return None
        H = self._K @ np.column_stack([R @ axis_u, R @ axis_v, R @ origin + t])
        level = self._mip_level(H, image_polygon, len(self._pyramids[index]))
        # the plane n . X = n . o in the camera frame: 1/Z = n^T K^-1 (u, v, 1) / (n . o)
        normal, point = R @ plane_normal, R @ origin + t
        inverse_depth = tuple((normal @ self._canvas.K_inv / float(normal @ point)).tolist())
        return _Layer(
            float(polygon[:, 2].mean()),
            self._pyramids[index][level],
            H,
            level,
            image_polygon,
            clipped,
            *box,
            inverse_depth,
        )

    def _point_layer(self, Xc):
        cam = self._canvas
        half = 0.5 * self.scene.point_size * cam.fx / Xc[2]
        centre = cam.project(Xc[None])[0][0]
        square = centre + half * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])
        box = self._box(square)
        if half < 1.0 or box is None:
            return None
        # sprite pixel (s, t) of the 64x64 checker maps to centre + (s - 32, t - 32) * half / 32
        scale = half / 32.0
        H = np.array(
            [
                [scale, 0.0, centre[0] - 32.0 * scale],
                [0.0, scale, centre[1] - 32.0 * scale],
                [0, 0, 1],
            ]
        )
        return _Layer(
            float(Xc[2]), self._checker, H, 0, square, False, *box, (0.0, 0.0, 1.0 / float(Xc[2]))
        )

    def _box(self, polygon: np.ndarray):
        """(rows, columns) slices of the image the polygon (pixels) covers, None when it misses the
        image."""
        if not np.all(np.isfinite(polygon)):
            return None
        (x0, y0), (x1, y1) = polygon.min(axis=0).tolist(), polygon.max(axis=0).tolist()
        x0, y0 = max(math.floor(x0), 0), max(math.floor(y0), 0)
        x1, y1 = (
            min(math.ceil(x1) + 1, self._canvas.width),
            min(math.ceil(y1) + 1, self._canvas.height),
        )
        if x1 <= x0 or y1 <= y0:
            return None
        return slice(y0, y1), slice(x0, x1)

    @staticmethod
    def _warp(layer) -> np.ndarray:
        """The layer's texture warped by its H into its box of the image: colour and alpha.

        Textures carry an alpha channel that bilinear warping turns into sub-pixel coverage at
        their borders, so plane edges are anti-aliased and corners on them move smoothly."""
        x0, y0 = layer.columns.start, layer.rows.start
        scale = np.diag([2.0**layer.level, 2.0**layer.level, 1.0])
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        size = (layer.columns.stop - x0, layer.rows.stop - y0)
        return cv2.warpPerspective(
            layer.texture,
            shift @ layer.H @ scale,
            size,
            flags=cv2.INTER_LINEAR,
            borderMode=cv2.BORDER_CONSTANT,
            borderValue=0,
        )

    @staticmethod
    def _coverage(layer, alpha: np.ndarray) -> np.ndarray:
        """The warped alpha, and where the plane was clipped by the near plane, within its polygon
        only."""
        if not layer.clipped:
            return alpha
        mask = np.zeros_like(alpha)
        vertices = np.round(
            (layer.polygon - [layer.columns.start, layer.rows.start]) * _SUBPIXEL
        ).astype(np.int32)
        cv2.fillConvexPoly(mask, vertices, 255, lineType=cv2.LINE_8, shift=_SUBPIXEL_BITS)
        return np.minimum(alpha, mask)

    @staticmethod
    def _mip_level(H, polygon, levels: int) -> int:
        """Finest pyramid level whose texels are at least a pixel wide at the polygon's centroid
        (no aliasing)."""
        centre = np.append(polygon.mean(axis=0), 1.0)
        Hinv = np.linalg.inv(H)
        q = Hinv @ centre
        # Jacobian of texture coordinates with respect to image coordinates at the centroid
        J = (Hinv[:2, :2] * q[2] - np.outer(q[:2], Hinv[2, :2])) / q[2] ** 2
        texels_per_pixel = np.sqrt(abs(np.linalg.det(J)))
        if not np.isfinite(texels_per_pixel) or texels_per_pixel <= 1.0:
            return 0
        return int(min(np.ceil(np.log2(texels_per_pixel)), levels - 1))
