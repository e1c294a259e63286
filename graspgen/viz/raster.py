"""A small numpy z-buffer rasteriser (no OpenGL): a perspective camera, triangles to pixels with
per-pixel depth and Gouraud colours, a floor grid, silhouette outlines and supersampled output.

Everything is vectorised over triangles in chunks: the fragments of a chunk are the pixel
centres inside each triangle's bounding box (``np.repeat`` over box sizes), tested with affine
barycentric coordinates and resolved with ``np.maximum.at`` on an inverse-depth buffer. Colours
are interpolated only for the winning fragment of each pixel.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

__all__ = ["Camera", "FrameBuffer", "Backdrop", "look_around", "fit_camera", "shadow_map", "finish"]

_UP = np.array([0.0, 0.0, 1.0])
_NEAR = 0.02  # metres: triangles with a vertex closer than this to the camera are dropped
_CHUNK = 1 << 20  # fragments per chunk


def _unit(v: np.ndarray) -> np.ndarray:
    n = np.linalg.norm(v, axis=-1, keepdims=True)
    return v / np.maximum(n, 1e-12)


@dataclass(frozen=True)
class Camera:
    """A perspective pin-hole camera looking from ``eye`` at ``target`` (world z-up).

    Attributes:
        eye, target: ``(3,)`` world positions, metres.
        fov: vertical field of view, degrees.
    """

    eye: tuple[float, float, float]
    target: tuple[float, float, float]
    fov: float = 35.0

    def basis(self) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """``right, up, forward`` unit vectors (forward points from the eye to the target)."""
        forward = _unit(np.asarray(self.target, float) - np.asarray(self.eye, float))
        right = np.cross(forward, _UP)
        if np.linalg.norm(right) < 1e-6:  # looking straight down or up
            right = np.array([1.0, 0.0, 0.0])
        right = _unit(right)
        return right, np.cross(right, forward), forward

    def focal(self, height: int) -> float:
        return 0.5 * height / np.tan(np.radians(self.fov) / 2)

    def project(self, points: np.ndarray, width: int, height: int) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Pixel coordinates ``x`` (right), ``y`` (down) and camera depth of ``(..., 3)`` points."""
        right, up, forward = self.basis()
        d = np.asarray(points, float) - np.asarray(self.eye, float)
        x, y, z = d @ right, d @ up, d @ forward
        f = self.focal(height)
        zs = np.where(z > 1e-9, z, 1e-9)
        return width / 2 + f * x / zs, height / 2 - f * y / zs, z


def look_around(target, distance: float, azimuth: float, elevation: float, fov: float = 35.0) -> Camera:
    """A camera ``distance`` from ``target`` at world ``azimuth`` (degrees from +x, counter-clockwise
    seen from above) and ``elevation`` (degrees above the horizon)."""
    a, e = np.radians(azimuth), np.radians(elevation)
    d = np.array([np.cos(a) * np.cos(e), np.sin(a) * np.cos(e), np.sin(e)])
    target = np.asarray(target, float)
    return Camera(tuple(target + distance * d), tuple(target), fov)


def fit_camera(points: np.ndarray, direction: np.ndarray, fov: float = 35.0, aspect: float = 1.0,
               margin: float = 1.12, min_distance: float = 0.3) -> Camera:  # fmt: skip
    """The camera looking along ``-direction`` (``direction`` points from the scene to the eye)
    whose view holds all ``points`` (``(N, 3)``), centred on their projection.

    ``aspect`` is width / height; ``margin`` > 1 leaves a border.
    """
    pts = np.asarray(points, float).reshape(-1, 3)
    d = _unit(np.asarray(direction, float))
    target = 0.5 * (pts.min(0) + pts.max(0))
    ty = np.tan(np.radians(fov) / 2) / margin
    tx = ty * aspect
    for _ in range(3):
        cam = Camera(tuple(target + d), tuple(target), fov)
        right, up, forward = cam.basis()
        rel = pts - target
        x, y, z = rel @ right, rel @ up, rel @ forward
        dist = max(min_distance, float(np.max(np.maximum(np.abs(x) / tx, np.abs(y) / ty) - z)))
        depth = dist + z
        # Re-centre on the projected extent (at the target's depth).
        u, v = x / depth, y / depth
        shift_x = 0.5 * (u.max() + u.min()) * dist
        shift_y = 0.5 * (v.max() + v.min()) * dist
        if abs(shift_x) < 1e-4 and abs(shift_y) < 1e-4:
            break
        target = target + shift_x * right + shift_y * up
    cam = Camera(tuple(target + d), tuple(target), fov)
    right, up, forward = cam.basis()
    rel = pts - target
    x, y, z = rel @ right, rel @ up, rel @ forward
    dist = max(min_distance, float(np.max(np.maximum(np.abs(x) / tx, np.abs(y) / ty) - z)))
    return Camera(tuple(target + dist * d), tuple(target), fov)


class FrameBuffer:
    """Inverse-depth buffer plus, per pixel, the winning triangle; triangles carry per-vertex
    colours and a group id (used for outlines). ``copy()`` is cheap enough to reuse a rendered
    static layer (floor-less object) for every frame of a video."""

    def __init__(self, camera: Camera, width: int, height: int):
        self.camera, self.width, self.height = camera, int(width), int(height)
        self.key = np.full(self.width * self.height, -np.inf, np.float32)  # 1 / depth
        self.tri = np.full(self.width * self.height, -1, np.int32)
        self._coef: list[np.ndarray] = []  # (F, 6) barycentric affine coefficients
        self._colours: list[np.ndarray] = []  # (F, 3, 3) vertex colours
        self._groups: list[np.ndarray] = []  # (F,) int8
        self.count = 0
        self.box = [self.height, 0, self.width, 0]  # rows r0:r1, columns c0:c1 touched

    def copy(self) -> FrameBuffer:
        out = FrameBuffer.__new__(FrameBuffer)
        out.camera, out.width, out.height = self.camera, self.width, self.height
        out.key, out.tri = self.key.copy(), self.tri.copy()
        out._coef, out._colours, out._groups = list(self._coef), list(self._colours), list(self._groups)
        out.count = self.count
        out.box = list(self.box)
        return out

    def add(self, triangles: np.ndarray, colours: np.ndarray, group: int | np.ndarray, cull: bool = False) -> None:
        """Rasterise world triangles ``(F, 3, 3)`` with vertex colours ``(F, 3, 3)`` (0–1).

        ``cull`` drops triangles facing away from the camera (counter-clockwise = front, seen
        from outside), for closed surfaces with consistent winding.
        """
        triangles = np.asarray(triangles, float)
        if len(triangles) == 0:
            return
        sx, sy, z = self.camera.project(triangles, self.width, self.height)
        keep = np.all(z > _NEAR, axis=1)
        colours = np.broadcast_to(np.asarray(colours, np.float32), triangles.shape)
        groups = np.broadcast_to(np.asarray(group, np.int8), (len(triangles),))
        sx, sy, z = sx[keep], sy[keep], z[keep]
        colours, groups = colours[keep], groups[keep]
        coef, idx = _rasterise(sx, sy, 1.0 / z, self.width, self.height, cull, self.key, self.tri, self.count, self.box)
        self._coef.append(coef)
        self._colours.append(colours[idx])
        self._groups.append(groups[idx])
        self.count += len(idx)

    def resolve(self) -> tuple[np.ndarray, np.ndarray, np.ndarray, tuple[int, int, int, int]]:
        """The covered box ``(r0, r1, c0, c1)`` of the image and, inside it, ``colour (h, w, 3)``
        float32, ``group (h, w)`` int8 (−1 empty) and ``depth (h, w)`` (``inf`` where empty)."""
        h, w = self.height, self.width
        r0, r1, c0, c1 = self.box
        if r1 <= r0 or c1 <= c0 or self.count == 0:
            box = (0, 0, 0, 0)
            return np.zeros((0, 0, 3), np.float32), np.zeros((0, 0), np.int8), np.zeros((0, 0), np.float32), box
        tri = self.tri.reshape(h, w)[r0:r1, c0:c1]
        key = self.key.reshape(h, w)[r0:r1, c0:c1]
        bh, bw = tri.shape
        colour = np.zeros((bh * bw, 3), np.float32)
        group = np.full(bh * bw, -1, np.int8)
        flat = tri.ravel()
        pix = np.nonzero(flat >= 0)[0]
        coef = np.concatenate(self._coef)
        cols_ = np.concatenate(self._colours)
        t = flat[pix]
        px = (pix % bw + c0).astype(np.float64) + 0.5
        py = (pix // bw + r0).astype(np.float64) + 0.5
        c = coef[t]
        l1 = np.clip(c[:, 0] * px + c[:, 1] * py + c[:, 2], 0, 1)[:, None]
        l2 = np.clip(c[:, 3] * px + c[:, 4] * py + c[:, 5], 0, 1)[:, None]
        s = l1 + l2
        over = s[:, 0] > 1
        l1[over] /= s[over]
        l2[over] /= s[over]
        vc = cols_[t]
        colour[pix] = vc[:, 0] + l1 * (vc[:, 1] - vc[:, 0]) + l2 * (vc[:, 2] - vc[:, 0])
        group[pix] = np.concatenate(self._groups)[t]
        with np.errstate(divide="ignore"):
            depth = np.where(key > 0, 1.0 / np.maximum(key, 1e-12), np.inf).astype(np.float32)
        return colour.reshape(bh, bw, 3), group.reshape(bh, bw), depth, (r0, r1, c0, c1)


def _rasterise(sx, sy, key, width, height, cull, key_buf, tri_buf, offset, box=None) -> tuple[np.ndarray, np.ndarray]:
    """Rasterise screen triangles into ``key_buf``/``tri_buf`` (flat, in place; bigger key wins).

    Scanline spans: for every row of a triangle's box the interval of pixel centres inside all
    three edges, so that fragments are exactly the covered pixels. Returns the barycentric
    coefficients ``(F', 6)`` of the kept triangles and their indices into the input; winning
    pixels store ``offset + k`` for kept triangle ``k``; ``box`` (a list ``[r0, r1, c0, c1]``)
    grows to hold the rows and columns touched.
    """
    x0, x1, x2 = sx[:, 0], sx[:, 1], sx[:, 2]
    y0, y1, y2 = sy[:, 0], sy[:, 1], sy[:, 2]
    e1x, e1y, e2x, e2y = x1 - x0, y1 - y0, x2 - x0, y2 - y0
    det = e1x * e2y - e2x * e1y
    ok = np.abs(det) > 1e-10
    if cull:
        ok &= det < 0  # y points down on screen: front faces turn clockwise there
    ymin, ymax = np.minimum(np.minimum(y0, y1), y2), np.maximum(np.maximum(y0, y1), y2)
    xmin, xmax = np.minimum(np.minimum(x0, x1), x2), np.maximum(np.maximum(x0, x1), x2)
    by0 = np.maximum(np.ceil(ymin - 0.5), 0)
    by1 = np.minimum(np.floor(ymax - 0.5), height - 1)
    ok &= (by1 >= by0) & (xmax >= 0) & (xmin <= width)
    idx = np.nonzero(ok)[0]
    if len(idx) == 0:
        return np.zeros((0, 6)), idx
    if box is not None:
        box[0] = min(box[0], int(by0[idx].min()))
        box[1] = max(box[1], int(by1[idx].max()) + 1)
        box[2] = min(box[2], max(int(np.floor(xmin[idx].min())), 0))
        box[3] = max(box[3], min(int(np.ceil(xmax[idx].max())) + 1, width))
    inv = 1.0 / det[idx]
    a1, b1 = e2y[idx] * inv, -e2x[idx] * inv
    a2, b2 = -e1y[idx] * inv, e1x[idx] * inv
    c1 = -(x0[idx] * a1 + y0[idx] * b1)
    c2 = -(x0[idx] * a2 + y0[idx] * b2)
    coef = np.stack([a1, b1, c1, a2, b2, c2], 1)
    k0 = key[idx, 0]
    dk1, dk2 = key[idx, 1] - k0, key[idx, 2] - k0
    ak, bk = a1 * dk1 + a2 * dk2, b1 * dk1 + b2 * dk2
    ck = k0 + c1 * dk1 + c2 * dk2
    # Rows.
    nrows = (by1[idx] - by0[idx] + 1).astype(np.int64)
    rt = np.repeat(np.arange(len(idx)), nrows)
    first = np.cumsum(nrows) - nrows
    yc = by0[idx][rt] + (np.arange(len(rt)) - first[rt]) + 0.5
    # The three edge half-planes l >= 0 with l = a x + b y + c, per row: bounds on x.
    lo = np.full(len(rt), -np.inf)
    hi = np.full(len(rt), np.inf)
    empty = np.zeros(len(rt), bool)
    for a, b, c in ((a1, b1, c1), (a2, b2, c2), (-a1 - a2, -b1 - b2, 1.0 - c1 - c2)):
        ar, rest = a[rt], b[rt] * yc + c[rt]
        with np.errstate(divide="ignore", invalid="ignore"):
            bound = -rest / ar
        pos, neg = ar > 1e-12, ar < -1e-12
        lo = np.where(pos, np.maximum(lo, bound), lo)
        hi = np.where(neg, np.minimum(hi, bound), hi)
        empty |= ~pos & ~neg & (rest < -1e-9)
    px0 = np.maximum(np.ceil(lo - 0.5 - 1e-4), 0)
    px1 = np.minimum(np.floor(hi - 0.5 + 1e-4), width - 1)
    count = np.where(empty | ~np.isfinite(px0) | ~np.isfinite(px1), 0, np.maximum(px1 - px0 + 1, 0)).astype(np.int64)
    keep = count > 0
    rt, yc, px0, count = rt[keep], yc[keep], px0[keep], count[keep]
    if len(rt) == 0:
        return coef, idx
    row_key = (ak[rt] * (px0 + 0.5) + bk[rt] * yc + ck[rt]).astype(np.float32)
    row_pix = ((yc - 0.5) * width + px0).astype(np.int64)
    akf = ak.astype(np.float32)
    ends = np.cumsum(count)
    lo_r = 0
    while lo_r < len(rt):
        base = ends[lo_r - 1] if lo_r else 0
        hi_r = max(int(np.searchsorted(ends, base + _CHUNK, side="right")), lo_r + 1)
        nn = count[lo_r:hi_r]
        r = np.repeat(np.arange(lo_r, hi_r), nn)
        lx = np.arange(int(nn.sum()), dtype=np.int64) - np.repeat(ends[lo_r:hi_r] - nn - base, nn)
        t = rt[r]
        kk = row_key[r] + akf[t] * lx.astype(np.float32)
        pix = row_pix[r] + lx
        np.maximum.at(key_buf, pix, kk)
        win = kk >= key_buf[pix]
        tri_buf[pix[win]] = (t[win] + offset).astype(np.int32)
        lo_r = hi_r
    return coef, idx


def _box_blur(a: np.ndarray, r: int) -> np.ndarray:
    """Separable box blur of a 2-D array with radius ``r`` (edge-clamped)."""
    if r <= 0:
        return a
    for axis in (0, 1):
        pad = [(0, 0), (0, 0)]
        pad[axis] = (r + 1, r)
        c = np.cumsum(np.pad(a, pad, mode="edge"), axis=axis)
        n = a.shape[axis]
        hi = np.take(c, np.arange(2 * r + 1, 2 * r + 1 + n), axis=axis)
        lo_ = np.take(c, np.arange(0, n), axis=axis)
        a = (hi - lo_) / (2 * r + 1)
    return a


def shadow_map(triangles: np.ndarray, origin: np.ndarray, shape: tuple[int, int], res: float,
               blur: float = 0.03, strength: float = 0.45, base: np.ndarray | None = None) -> np.ndarray:  # fmt: skip
    """The vertical drop shadow of world triangles ``(F, 3, 3)`` on a floor texture of ``shape``
    ``(ny, nx)`` texels of ``res`` metres from xy ``origin``: 0–``strength``, darker under low
    geometry (feet) than under high (an object on a table). ``base``: a height texture
    (:func:`lowest_surface`) of static geometry to start from."""
    ny, nx = shape
    low = lowest_surface(triangles, origin, shape, res, base)
    cover = np.where(np.isfinite(low), strength * (1.0 - 0.6 * np.clip(low / 1.2, 0, 1)), 0.0)
    r = max(1, int(round(blur / res)))
    return _box_blur(_box_blur(cover, r), r).astype(np.float32)


def lowest_surface(
    triangles: np.ndarray | None, origin, shape, res: float, base: np.ndarray | None = None
) -> np.ndarray:
    """``(ny, nx)`` height of the lowest surface above each floor texel (``inf`` where none)."""
    ny, nx = shape
    key = (
        np.full(nx * ny, -np.inf, np.float32)
        if base is None
        else np.where(np.isfinite(base), -base, -np.inf).astype(np.float32).ravel()
    )
    tri = np.full(nx * ny, -1, np.int32)
    tri[np.isfinite(key)] = 0
    if triangles is not None and len(triangles):
        sx = (triangles[..., 0] - origin[0]) / res
        sy = (triangles[..., 1] - origin[1]) / res
        height = np.maximum(triangles[..., 2], 0.0)
        _rasterise(sx, sy, -height, nx, ny, False, key, tri, 0)  # the lowest surface wins
    return np.where(tri >= 0, -key, np.inf).reshape(ny, nx)


_FLOOR = np.array([0.87, 0.87, 0.85], np.float32)
_GRID = np.array([0.58, 0.60, 0.62], np.float32)


def background(width: int, height: int) -> np.ndarray:
    """A soft vertical gradient, ``(H, W, 3)`` float32."""
    t = np.linspace(0.0, 1.0, height, dtype=np.float32)[:, None, None]
    top, bottom = np.array([0.80, 0.85, 0.92], np.float32), np.array([0.97, 0.97, 0.98], np.float32)
    return np.broadcast_to(top + t * (bottom - top), (height, width, 3)).copy()


class Backdrop:
    """Background and floor as one camera sees them, computed once: the floor z = 0 with grid
    lines every ``spacing`` metres, fading out beyond ``radius`` (xy metres) around ``centre``,
    and the lookup that lays a drop-shadow texture over ``shadow_bounds`` (``(2, 2)`` xy min,
    max) onto it. ``floor=False`` gives the background alone."""

    def __init__(self, camera: Camera, width: int, height: int, centre=None, radius: float = 2.0,
                 shadow_bounds: np.ndarray | None = None, spacing: float = 0.5, floor: bool = True,
                 shadow_res: float = 0.015, line_scale: int = 1):  # fmt: skip
        self.width, self.height = width, height
        self.image = background(width, height)
        self.depth = np.full((height, width), np.inf, np.float32)
        self.shadow_pix = np.zeros(0, np.int64)
        self.shadow_shape = (0, 0)
        self.shadow_base = None
        self._image8 = None
        if not floor:
            return
        right, up, forward = camera.basis()
        f = camera.focal(height)
        px = ((np.arange(width) + 0.5 - width / 2) / f).astype(np.float32)
        py = (-(np.arange(height) + 0.5 - height / 2) / f).astype(np.float32)
        ex, ey, ez = (float(v) for v in camera.eye)
        # Ray direction with unit forward component: the ray parameter is the camera depth. The
        # camera has no roll (right is horizontal), so the floor fills the rows below the horizon.
        dz_row = float(forward[2]) + py * float(up[2])
        rows = np.nonzero(dz_row < -1e-6)[0]
        if len(rows) == 0 or ez <= 0:
            return
        r0 = int(rows[0])
        py = py[r0:, None]
        t = (-ez / dz_row[r0:, None]).astype(np.float32) + np.zeros((1, width), np.float32)
        x = ex + t * (float(forward[0]) + px[None, :] * float(right[0]) + py * float(up[0]))
        y = ey + t * (float(forward[1]) + px[None, :] * float(right[1]) + py * float(up[1]))
        # Grid lines, anti-aliased by the pixel footprint, computed on the output pixels
        # (``line_scale`` × coarser) and repeated onto the fine ones.
        k = max(1, int(line_scale))
        xs, ys = x[k // 2 :: k, k // 2 :: k], y[k // 2 :: k, k // 2 :: k]
        line = np.zeros(xs.shape, np.float32)
        half = 0.006
        for coord in (xs, ys):
            fw = np.empty_like(coord)
            if coord.shape[1] > 1:
                fw[:, :-1] = np.abs(np.diff(coord, axis=1))
                fw[:, -1] = fw[:, -2]
            else:
                fw[:] = 0
            if coord.shape[0] > 1:
                fw[:-1] += np.abs(np.diff(coord, axis=0))
            fw = np.maximum(fw, 1e-6)
            q = coord * (1.0 / spacing)
            dist = np.abs(q - np.round(q)) * spacing
            a = np.clip((half + 0.5 * fw - dist) / fw, 0, 1) * np.clip(2 * half / fw, 0.15, 1)
            np.maximum(line, a, out=line)
        if k > 1:
            line = np.repeat(np.repeat(line, k, 0), k, 1)
            if line.shape[0] < x.shape[0]:  # the horizon row need not fall on a multiple of k
                line = np.concatenate([np.repeat(line[:1], x.shape[0] - line.shape[0], 0), line])
            line = line[-x.shape[0] :, : x.shape[1]]
        cx, cy = (0.0, 0.0) if centre is None else (float(centre[0]), float(centre[1]))
        r = np.hypot(x - cx, y - cy)
        alpha = np.clip(1.0 - (r - radius), 0, 1)[..., None]
        floor_colour = _FLOOR + line[..., None] * (_GRID - _FLOOR)
        floor_colour *= alpha  # premultiplied
        view = self.image[r0:]
        view *= 1 - alpha
        view += floor_colour
        self.depth[r0:] = np.where(alpha[..., 0] > 0, t, np.inf)
        if shadow_bounds is not None:
            lo = np.floor(np.asarray(shadow_bounds[0], float) / shadow_res) * shadow_res
            nx, ny = (np.ceil((np.asarray(shadow_bounds[1]) - lo) / shadow_res).astype(int) + 1).tolist()
            nx, ny = min(nx, 1024), min(ny, 1024)
            i = np.floor((x - float(lo[0])) * (1.0 / shadow_res)).astype(np.int32)
            j = np.floor((y - float(lo[1])) * (1.0 / shadow_res)).astype(np.int32)
            inside = (alpha[..., 0] > 0) & (i >= 0) & (i < nx) & (j >= 0) & (j < ny)
            local = np.nonzero(inside.ravel())[0]
            self.shadow_pix = local + r0 * width
            self.shadow_texel = j.ravel()[local].astype(np.int64) * nx + i.ravel()[local]
            self.shadow_weight = floor_colour.reshape(-1, 3)[local]
            self.shadow_origin, self.shadow_shape, self.shadow_res = lo, (ny, nx), shadow_res

    def add_static_shadow(self, triangles: np.ndarray) -> None:
        """Geometry that casts the same shadow on every frame (the object)."""
        if len(self.shadow_pix):
            self.shadow_base = lowest_surface(
                triangles, self.shadow_origin, self.shadow_shape, self.shadow_res, self.shadow_base
            )

    def with_shadow(self, triangles: np.ndarray | None) -> np.ndarray:
        """The backdrop image ``(H, W, 3)`` uint8 with the drop shadow of ``triangles`` (and of
        the static geometry) on the floor."""
        if self._image8 is None:
            self._image8 = _to_u8(self.image)
            self._shadow_colour = self.image.reshape(-1, 3)[self.shadow_pix]
        image = self._image8.copy()
        if len(self.shadow_pix) == 0:
            return image
        value = shadow_map(
            triangles, self.shadow_origin, self.shadow_shape, self.shadow_res, base=self.shadow_base
        ).ravel()
        value = value[self.shadow_texel]
        dark = np.nonzero(value > 1e-3)[0]
        flat = image.reshape(-1, 3)
        flat[self.shadow_pix[dark]] = _to_u8(self._shadow_colour[dark] - self.shadow_weight[dark] * value[dark, None])
        return image


def _to_u8(a: np.ndarray) -> np.ndarray:
    return (np.clip(a, 0, 1) * 255 + 0.5).astype(np.uint8)


def finish(buffer: FrameBuffer, backdrop: Backdrop, shadow_triangles: np.ndarray | None = None,
           outline: bool = True, supersample: int = 2) -> np.ndarray:  # fmt: skip
    """Composite the geometry over the backdrop (depth-tested against the floor), draw
    silhouette outlines and downscale: returns ``(H / supersample, W / supersample, 3)`` uint8."""
    from PIL import Image

    image = backdrop.with_shadow(shadow_triangles)
    colour, group, depth, (r0, r1, c0, c1) = buffer.resolve()
    if r1 > r0:
        # One pixel of margin around the covered box, so that its silhouette gets outlined.
        R0, R1, C0, C1 = max(r0 - 1, 0), min(r1 + 1, buffer.height), max(c0 - 1, 0), min(c1 + 1, buffer.width)
        pad = ((r0 - R0, R1 - r1), (c0 - C0, C1 - c1))
        group = np.pad(group, pad, constant_values=-1)
        depth = np.pad(depth, pad, constant_values=np.inf)
        colour = np.pad(colour, (*pad, (0, 0)))
        view = image[R0:R1, C0:C1]
        geom = (group >= 0) & (depth <= backdrop.depth[R0:R1, C0:C1])
        view[geom] = _to_u8(colour[geom])
        if outline:
            h, w = group.shape
            # Groups: 1 object mesh, 5 object points (one outline group), ≥ 2 body parts (another);
            # no creases inside point splats (every splat would get one).
            g = np.where(geom, np.where(group == 5, 1, np.minimum(group, 2)), -1)
            d = np.where(geom & (group != 5), depth, np.nan)
            edge = np.zeros((h, w), bool)
            for dy, dx in ((0, 1), (1, 0)):
                a_g, b_g = g[: h - dy, : w - dx], g[dy:, dx:]
                a_d, b_d = d[: h - dy, : w - dx], d[dy:, dx:]
                with np.errstate(invalid="ignore"):
                    jump = np.abs(a_d - b_d) > 0.04 * np.minimum(a_d, b_d)
                e = (a_g != b_g) | ((a_g >= 0) & jump)  # nan (splats) never jumps
                edge[: h - dy, : w - dx] |= e
                edge[dy:, dx:] |= e
            view[edge] = (view[edge] * 0.35).astype(np.uint8)
    if supersample > 1:
        image = np.asarray(Image.fromarray(image).reduce(supersample))
    return image
