"""Render a scene: each visible plane warped into the camera by one homography, far to near.

A plane's texture pixel (s, t) is the scene point X = c0 + s a_u + t a_v, so its image is
p ~ K [R^T a_u, R^T a_v, R^T (c0 - c)] (s, t, 1): a homography whatever the pose. Only the part
of the plane in front of the camera is drawn: the plane's polygon is clipped against the near
plane z = NEAR in the camera frame, and the warped texture is copied inside that polygon only.
Textures are sampled from a mip level matched to their footprint, so distant planes do not alias.
"""
import cv2
import numpy as np

from ..camera import Camera
from ..pose import invert
from .scene import Scene
from .textures import mip_pyramid

NEAR = 0.02
_SUBPIXEL_BITS = 4
_SUBPIXEL = float(1 << _SUBPIXEL_BITS)


def clip_polygon_near(points: np.ndarray, near: float = NEAR) -> np.ndarray:
    """Sutherland-Hodgman clip of a camera-frame polygon (n, 3) to the half-space z >= near."""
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


def _composite(roi: np.ndarray, colour: np.ndarray, alpha: np.ndarray) -> None:
    """roi <- colour * a + roi * (1 - a), with a = alpha / 255 (painter's compositing, in place)."""
    if roi.ndim == 2:
        colour = colour[..., 0]
    a = alpha.astype(np.float32) * np.float32(1.0 / 255.0)
    roi[...] = cv2.blendLinear(np.ascontiguousarray(colour), np.ascontiguousarray(roi), a, 1.0 - a)


class Renderer:
    """Draws a Scene as seen from a camera pose (scene_T_camera), grey (mono8) or BGR."""

    def __init__(self, scene: Scene, camera: Camera = None, color: bool = False, blur_sigma: float = 0.7):
        self.scene = scene
        self.blur_sigma = blur_sigma
        self.camera = camera or scene.camera
        self.color = color
        self._pyramids = [mip_pyramid(self._with_alpha(p.texture)) for p in scene.planes]
        self._checker = self._point_sprite()

    def _with_alpha(self, bgr: np.ndarray) -> np.ndarray:
        """Texture in the render's colour space plus an opaque alpha channel, four channels either
        way: OpenCV's bilinear warp has vector code for 1, 3 and 4 channels, not 2 (grey +
        alpha), and gives the same values faster with the grey level three times (20 %)."""
        colour = bgr if self.color else cv2.cvtColor(cv2.cvtColor(bgr, cv2.COLOR_BGR2GRAY), cv2.COLOR_GRAY2BGR)
        return np.dstack([colour, np.full(bgr.shape[:2], 255, np.uint8)])

    def _point_sprite(self) -> np.ndarray:
        """A 2x2 checker, the mark drawn at each free 3-D point: its centre is an X-corner."""
        sprite = np.full((64, 64), 235, np.uint8)
        sprite[:32, :32] = 20
        sprite[32:, 32:] = 20
        return self._with_alpha(cv2.cvtColor(sprite, cv2.COLOR_GRAY2BGR))

    def render(self, pose: np.ndarray, gain: float = 1.0, noise_sigma: float = 0.0, rng=None) -> np.ndarray:
        """The image seen from `pose`; optional illumination gain and Gaussian pixel noise (grey levels)."""
        cam = self.camera
        shape = cam.shape + ((3,) if self.color else ())
        image = np.full(shape, self.scene.background, np.uint8)
        cam_T_scene = invert(pose)
        for _, draw in sorted(self._drawables(cam_T_scene), key=lambda item: -item[0]):
            draw(image)
        if self.blur_sigma > 0:
            cv2.GaussianBlur(image, (0, 0), self.blur_sigma, dst=image)
        if gain != 1.0 or noise_sigma > 0.0:
            out = image.astype(np.float32) * gain
            if noise_sigma > 0.0:
                rng = rng if rng is not None else np.random.default_rng()
                out += rng.normal(0.0, noise_sigma, out.shape).astype(np.float32)
            image = np.clip(out + 0.5, 0, 255).astype(np.uint8)
        return image

    def _drawables(self, cam_T_scene: np.ndarray):
        """(depth, draw function) for each plane and point in front of the camera."""
        R, t = cam_T_scene[:3, :3], cam_T_scene[:3, 3]
        centre = -R.T @ t
        for index, plane in enumerate(self.scene.planes):
            if not plane.two_sided and plane.normal @ (centre - plane.origin) <= 0:
                continue
            camera_corners = plane.corners @ R.T + t
            polygon = clip_polygon_near(camera_corners)
            if len(polygon) >= 3:
                clipped = bool(np.any(camera_corners[:, 2] < NEAR))
                yield float(polygon[:, 2].mean()), self._plane_drawer(index, R, t, polygon, clipped)
        for point in self.scene.points:
            Xc = R @ point + t
            if Xc[2] > NEAR:
                yield float(Xc[2]), self._point_drawer(Xc)

    def _plane_drawer(self, index, R, t, polygon, clipped):
        cam, plane = self.camera, self.scene.planes[index]
        H = cam.K @ np.column_stack([R @ plane.axis_u, R @ plane.axis_v, R @ plane.origin + t])
        image_polygon = cam.project(polygon)[0]

        def draw(image):
            self._warp_into(image, self._pyramids[index], H, image_polygon, clipped)

        return draw

    def _point_drawer(self, Xc):
        cam = self.camera
        half = 0.5 * self.scene.point_size * cam.fx / Xc[2]
        centre = cam.project(Xc[None])[0][0]
        # sprite pixel (s, t) of the 64x64 checker maps to centre + (s - 32, t - 32) * half / 32
        scale = half / 32.0
        H = np.array([[scale, 0.0, centre[0] - 32.0 * scale], [0.0, scale, centre[1] - 32.0 * scale], [0, 0, 1]])
        square = centre + half * np.array([[-1, -1], [1, -1], [1, 1], [-1, 1]])

        def draw(image):
            if half >= 1.0:
                self._warp_into(image, [self._checker], H, square, clipped=False)

        return draw

    def _warp_into(self, image, pyramid, H, polygon, clipped=True):
        """Warp the texture by H into the image, inside `polygon` (pixels) only.

        Textures carry an alpha channel that bilinear warping turns into sub-pixel coverage at
        their borders, so plane edges are anti-aliased and corners on them move smoothly.
        When the plane was clipped by the near plane, coverage is also limited to the polygon.
        """
        height, width = image.shape[:2]
        x0, y0 = np.floor(polygon.min(axis=0)).astype(int)
        x1, y1 = np.ceil(polygon.max(axis=0)).astype(int) + 1
        x0, y0, x1, y1 = max(x0, 0), max(y0, 0), min(x1, width), min(y1, height)
        if x1 <= x0 or y1 <= y0:
            return
        level = self._mip_level(H, polygon, len(pyramid))
        scale = np.diag([2.0**level, 2.0**level, 1.0])
        shift = np.array([[1.0, 0.0, -x0], [0.0, 1.0, -y0], [0.0, 0.0, 1.0]])
        warped = cv2.warpPerspective(
            pyramid[level], shift @ H @ scale, (x1 - x0, y1 - y0),
            flags=cv2.INTER_LINEAR, borderMode=cv2.BORDER_CONSTANT, borderValue=0,
        )
        alpha = warped[..., -1]
        if clipped:
            mask = np.zeros_like(alpha)
            vertices = np.round((polygon - [x0, y0]) * _SUBPIXEL).astype(np.int32)
            cv2.fillConvexPoly(mask, vertices, 255, lineType=cv2.LINE_8, shift=_SUBPIXEL_BITS)
            alpha = np.minimum(alpha, mask)
        _composite(image[y0:y1, x0:x1], warped[..., :-1], alpha)

    @staticmethod
    def _mip_level(H, polygon, levels: int) -> int:
        """Finest pyramid level whose texels are at least a pixel wide at the polygon's centroid (no aliasing)."""
        centre = np.append(polygon.mean(axis=0), 1.0)
        Hinv = np.linalg.inv(H)
        q = Hinv @ centre
        # Jacobian of texture coordinates with respect to image coordinates at the centroid
        J = (Hinv[:2, :2] * q[2] - np.outer(q[:2], Hinv[2, :2])) / q[2] ** 2
        texels_per_pixel = np.sqrt(abs(np.linalg.det(J)))
        if not np.isfinite(texels_per_pixel) or texels_per_pixel <= 1.0:
            return 0
        return int(min(np.ceil(np.log2(texels_per_pixel)), levels - 1))
