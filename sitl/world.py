"""The simulated world: a flat textured ground with the landing pad, distractors and shadows.

The ground is baked lazily into top-down maps (``map_px`` square, north up), one per
resolution level ``finest_m_px * 2**k`` and map centre; a frame picks the level whose texel
matches the finest ground sample distance in view (mip-mapping, so high altitudes do not alias)
and renders with one perspective warp (``sitl.camera``). Every map is drawn from the same
world-anchored functions (hashed value noise, signed distances of the pad and the distractors),
so levels agree with each other and a pose renders the same whichever maps exist.

Everything random comes from the seed given to :class:`World`: the texture, the distractors and
shadows, and the per-frame sensor noise (a frame sequence replays for the same calls).
"""

from __future__ import annotations

import logging
import math
from collections import OrderedDict
from collections.abc import Callable
from dataclasses import dataclass, field, replace

import cv2
import numpy as np

from sitl.camera import (CameraParams, CameraPose, ground_ray_coefficients, image_from_ground,
                         warp_ground_map)
from sitl.marker import MarkerParams, box_sdf, coverage

logger = logging.getLogger(__name__)

GRASS_BGR = np.array([52.0, 112.0, 82.0], np.float32)
SOIL_BGR = np.array([82.0, 112.0, 140.0], np.float32)
PLAIN_GROUND_BGR = np.array([96.0, 118.0, 116.0], np.float32)
SHEET_BGR = np.array([232.0, 234.0, 234.0], np.float32)
INK_BGR = np.array([24.0, 24.0, 26.0], np.float32)
SKY_BGR = (236, 214, 196)
HAZE_BGR = (150, 160, 158)
# Far cut for the ground: rays meeting it beyond this many altitudes count as horizon haze/sky.
FAR_ALTITUDES = 400.0
# The map must hold the ground within this many altitudes; farther ground near the horizon may
# fall off it and read as haze rather than forcing a map too coarse for the near ground.
NEAR_ALTITUDES = 30.0
MAX_CACHED_MAPS = 8
COARSE = 16  # the smooth fields' grid is this many texels per cell
FINE_TILE_CUTOFF = 64  # octaves finer than this many texels come from the periodic tile
DETAIL_TOP_M = 1.024  # the coarsest octave of brightness detail
DETAIL_PERIOD_CELLS = 32  # detail octaves repeat every this many of their own wavelengths
DETAIL_CONTRAST = 0.16
GRADIENT_HALF_SPAN_M = 20.0


@dataclass(frozen=True, slots=True)
class Distractor:
    """A dark shape on the ground, similar in size to the pad's parts (metres, radians)."""

    kind: str  # "disc" (size_a = radius), "box" (half sizes), "ring" (radius, width), "blob"
    north_m: float
    east_m: float
    yaw_rad: float
    size_a_m: float
    size_b_m: float
    shade: float  # albedo 0..1

    KINDS = ("disc", "box", "ring", "blob")

    def __post_init__(self) -> None:
        if self.kind not in self.KINDS:
            raise ValueError(f"distractor kind must be one of {self.KINDS}, got {self.kind!r}")
        if not (self.size_a_m > 0 and self.size_b_m >= 0 and 0 <= self.shade <= 1):
            raise ValueError("distractor sizes must be positive and its shade in [0, 1]")

    def sdf(self, x: np.ndarray, y: np.ndarray) -> np.ndarray:
        if self.kind == "disc":
            return np.hypot(x, y) - self.size_a_m
        if self.kind == "box":
            return box_sdf(x, y, self.size_a_m, self.size_b_m)
        if self.kind == "ring":
            return np.abs(np.hypot(x, y) - self.size_a_m) - self.size_b_m / 2
        return _ellipse_sdf(x, y, self.size_a_m, self.size_b_m)

    @property
    def radius_m(self) -> float:
        """Radius of a circle around its centre that holds the whole shape."""
        return math.hypot(self.size_a_m, self.size_b_m) + self.size_b_m


@dataclass(frozen=True, slots=True)
class Shadow:
    """A soft elliptic shadow (of a tree or a building) darkening whatever lies under it."""

    north_m: float
    east_m: float
    yaw_rad: float
    semi_a_m: float
    semi_b_m: float
    strength: float  # fraction of light removed in the umbra
    penumbra_m: float
    #: Outline wobble (a tree's canopy): relative amplitudes and phases of harmonics 2, 3, ...
    lobes: tuple[tuple[float, float], ...] = ()


@dataclass(frozen=True, slots=True)
class WorldParams:
    """What the world holds and how the sensor degrades the image. Angles in radians."""

    marker: MarkerParams = field(default_factory=MarkerParams)
    pad_north_m: float = 0.0
    pad_east_m: float = 0.0
    pad_yaw_rad: float = 0.0
    ground_texture: bool = True
    texture_contrast: float = 1.0
    distractors: int = 14
    distractor_radius_m: float = 14.0
    shadows: int = 3
    shadow_strength: float = 0.4
    #: Relative brightness change from one side of a 40 m scene to the other (sun, clouds).
    lighting_gradient: float = 0.3
    #: Relative darkening of the frame's corners (lens vignetting).
    vignetting: float = 0.25
    noise_std: float = 3.0  # grey levels
    blur_sigma_px: float = 0.0
    map_px: int = 2048
    finest_m_px: float = 0.001
    levels: int = 9

    def __post_init__(self) -> None:
        for name in ("pad_north_m", "pad_east_m", "pad_yaw_rad"):
            if not math.isfinite(getattr(self, name)):
                raise ValueError(f"WorldParams.{name} must be finite")
        for name in ("texture_contrast", "distractor_radius_m", "shadow_strength",
                     "lighting_gradient", "vignetting", "noise_std", "blur_sigma_px"):
            value = getattr(self, name)
            if not (math.isfinite(value) and value >= 0):
                raise ValueError(f"WorldParams.{name} must be >= 0, got {value}")
        if self.shadow_strength > 1 or self.vignetting > 1 or self.lighting_gradient > 1:
            raise ValueError("shadow_strength, vignetting and lighting_gradient must be <= 1")
        if self.distractors < 0 or self.shadows < 0:
            raise ValueError("distractor and shadow counts must be >= 0")
        if self.map_px < 256 or self.levels < 1 or not self.finest_m_px > 0:
            raise ValueError("map_px must be >= 256, levels >= 1, finest_m_px > 0")

    @classmethod
    def clean(cls, **overrides: object) -> "WorldParams":
        """The plain view: textured ground and the pad only; no distractors, shadows, lighting
        gradient, vignetting, noise or blur."""
        plain: dict[str, object] = dict(distractors=0, shadows=0, lighting_gradient=0.0,
                                        vignetting=0.0, noise_std=0.0, blur_sigma_px=0.0)
        plain.update(overrides)
        return cls(**plain)  # type: ignore[arg-type]

    def with_pad(self, north_m: float, east_m: float, yaw_rad: float) -> "WorldParams":
        return replace(self, pad_north_m=north_m, pad_east_m=east_m, pad_yaw_rad=yaw_rad)


class _GroundMap:
    """One baked map: grey at once, BGR merged from its planes only when a BGR frame asks.
    Map pixel (col, row) -> ground: north = north0 - row*res, east = east0 + col*res."""

    def __init__(self, planes: list[np.ndarray], north0_m: float, east0_m: float,
                 res_m: float) -> None:
        blue, green, red = planes
        # ITU-R BT.601 luma, as cv2.COLOR_BGR2GRAY.
        self.gray = cv2.addWeighted(cv2.addWeighted(blue, 0.114, green, 0.587, 0.0), 1.0,
                                    red, 0.299, 0.0)
        self._planes: list[np.ndarray] | None = planes
        self._bgr: np.ndarray | None = None
        self.north0_m, self.east0_m, self.res_m = north0_m, east0_m, res_m

    @property
    def bgr(self) -> np.ndarray:
        if self._bgr is None:
            assert self._planes is not None
            self._bgr = cv2.merge(self._planes)
            self._planes = None
        return self._bgr

    def image_from_map(self, image_from_ground_h: np.ndarray) -> np.ndarray:
        ground_from_map = np.array([[0.0, -self.res_m, self.north0_m],
                                    [self.res_m, 0.0, self.east0_m], [0.0, 0.0, 1.0]])
        return image_from_ground_h @ ground_from_map

    def holds(self, lo_ne: np.ndarray, hi_ne: np.ndarray) -> bool:
        """Whether the box [lo, hi] (north, east) lies inside, a texel from the edges."""
        size = self.gray.shape[0]
        north_lo = self.north0_m - (size - 2) * self.res_m
        east_hi = self.east0_m + (size - 2) * self.res_m
        return bool(lo_ne[0] >= north_lo and hi_ne[0] <= self.north0_m - self.res_m
                    and lo_ne[1] >= self.east0_m + self.res_m and hi_ne[1] <= east_hi)


class World:
    """The ground, the pad, the clutter, and the sensor's degradations, from one seed."""

    def __init__(self, params: WorldParams | None = None,
                 seed: int | np.random.Generator = 0) -> None:
        self.params = params or WorldParams()
        rng = seed if isinstance(seed, np.random.Generator) else np.random.default_rng(seed)
        scene_rng, self._frame_rng = rng.spawn(2)
        self._texture_seed = int(scene_rng.integers(1, 2**62))
        self._light_dir_rad = float(scene_rng.uniform(0, 2 * math.pi))
        self.distractors = self._place_distractors(scene_rng)
        self.shadows = self._place_shadows(scene_rng)
        self._maps: OrderedDict[tuple[int, int, int], _GroundMap] = OrderedDict()
        self._fine_tiles: dict[int, np.ndarray] = {}
        self._frame_effects: dict[tuple[int, int, bool], _FrameEffects] = {}

    # --- geometry the camera's ground truth needs -------------------------------------------

    def pad_to_world(self, x_m: np.ndarray, y_m: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Pad-frame points (x along the heading, y right) -> world (north, east)."""
        p = self.params
        c, s = math.cos(p.pad_yaw_rad), math.sin(p.pad_yaw_rad)
        return p.pad_north_m + c * x_m - s * y_m, p.pad_east_m + s * x_m + c * y_m

    def world_to_pad(self, north_m: np.ndarray, east_m: np.ndarray
                     ) -> tuple[np.ndarray, np.ndarray]:
        p = self.params
        c, s = math.cos(p.pad_yaw_rad), math.sin(p.pad_yaw_rad)
        dn, de = north_m - p.pad_north_m, east_m - p.pad_east_m
        return c * dn + s * de, -s * dn + c * de

    def pad_points_world_m(self, ring_samples: int = 72) -> dict[str, np.ndarray]:
        """The pad's centre, square and rectangle centroids (3,) and its outer ring (N x 3), NED."""
        m = self.params.marker
        angles = np.linspace(0, 2 * math.pi, ring_samples, endpoint=False)
        ring_n, ring_e = self.pad_to_world(m.ring_outer_radius_m * np.cos(angles),
                                           m.ring_outer_radius_m * np.sin(angles))

        def at(x: float, y: float) -> np.ndarray:
            n, e = self.pad_to_world(np.float64(x), np.float64(y))
            return np.array([float(n), float(e), 0.0])

        return {"centre": at(0.0, 0.0), "square": at(*m.square_centroid_m),
                "rectangle": at(*m.rect_centroid_m),
                "ring": np.column_stack([ring_n, ring_e, np.zeros_like(ring_n)])}

    # --- rendering ----------------------------------------------------------------------------

    def render(self, camera: CameraParams, cam: CameraPose, gray: bool) -> np.ndarray:
        """One frame from the camera at ``cam``: BGR (H x W x 3) or grey (H x W) uint8."""
        w, h = camera.width_px, camera.height_px
        altitude = -float(cam.position_world_m[2])
        if altitude <= 1e-3:
            logger.debug("camera at or below the ground: black frame")
            return np.zeros((h, w) if gray else (h, w, 3), np.uint8)
        h_ig = image_from_ground(camera, cam)
        ray = ground_ray_coefficients(camera, cam)
        s_far = 1.0 / FAR_ALTITUDES
        corners = np.array([[0.0, 0.0], [w - 1.0, 0.0], [w - 1.0, h - 1.0], [0.0, h - 1.0]])
        ground_poly = _clip_polygon(corners, ray, s_far)
        if len(ground_poly) < 3:
            frame = np.empty((h, w) if gray else (h, w, 3), np.uint8)
            frame[...] = _shade(SKY_BGR, gray)
            return self._sensor(frame, camera, gray)
        near_poly = _clip_polygon(corners, ray, 1.0 / NEAR_ALTITUDES)
        ground_map = self._map_for_view(cam, h_ig, near_poly if len(near_poly) >= 3
                                        else ground_poly)
        frame = warp_ground_map(ground_map.gray if gray else ground_map.bgr,
                                ground_map.image_from_map(h_ig), (w, h), _shade(HAZE_BGR, gray))
        sky_poly = _clip_polygon(corners, -ray, -s_far)
        if len(sky_poly) >= 3:
            cv2.fillConvexPoly(frame, np.round(sky_poly).astype(np.int32), _shade(SKY_BGR, gray))
        return self._sensor(frame, camera, gray)

    def _sensor(self, frame: np.ndarray, camera: CameraParams, gray: bool) -> np.ndarray:
        key = (camera.width_px, camera.height_px, gray)
        effects = self._frame_effects.get(key)
        if effects is None:
            effects = _FrameEffects(self.params, frame.shape, self._frame_rng)
            self._frame_effects[key] = effects
        return effects.apply(frame, self._frame_rng)

    def _map_for_view(self, cam: CameraPose, h_ig: np.ndarray,
                      ground_poly: np.ndarray) -> _GroundMap:
        """The ground map whose texel best matches the finest ground sample distance in view."""
        g_from_i = np.linalg.inv(h_ig)
        probes = [ground_poly]
        # Sampling is finest at the nadir (the ground point under the camera) when it is in view.
        nadir = _apply_h(h_ig, cam.position_world_m[None, :2])
        if _in_polygon(nadir[0], ground_poly):
            probes.append(nadir)
        gsd = float(np.min(_ground_sample_m(g_from_i, np.vstack(probes))))
        ground = _apply_h(g_from_i, ground_poly)
        lo, hi = ground.min(axis=0), ground.max(axis=0)
        p = self.params
        level = int(np.clip(round(math.log2(max(gsd, 1e-9) / p.finest_m_px)), 0, p.levels - 1))
        while True:
            # A baked map of this level that holds the view serves it (no re-centring while
            # the view wanders inside one); otherwise bake one centred on the view.
            for key, cached in reversed(self._maps.items()):
                if key[0] == level and cached.holds(lo, hi):
                    self._maps.move_to_end(key)
                    return cached
            res = p.finest_m_px * 2.0 ** level
            half = p.map_px / 2.0 * res
            step = p.map_px * res / 8.0
            centre = np.round((lo + hi) / 2.0 / step)
            c_ne = centre * step
            fits = np.all(lo >= c_ne - half + 2 * res) and np.all(hi <= c_ne + half - 2 * res)
            if fits or level == p.levels - 1:
                return self._ground_map(level, int(centre[0]), int(centre[1]))
            level += 1

    def _ground_map(self, level: int, ci: int, cj: int) -> _GroundMap:
        key = (level, ci, cj)
        cached = self._maps.get(key)
        if cached is not None:
            self._maps.move_to_end(key)
            return cached
        p = self.params
        res = p.finest_m_px * 2.0 ** level
        step = p.map_px * res / 8.0
        half = p.map_px / 2.0 * res
        # Texel-aligned origin (a whole number of texels from the world origin), so the
        # periodic fine texture lines up between maps of a level.
        north0, east0 = ci * step + half, cj * step - half
        logger.debug("baking ground map level %d (%.1f mm/px) at %.1f N %.1f E",
                     level, res * 1e3, ci * step, cj * step)
        ground_map = _GroundMap(self._bake(level, north0, east0, res), north0, east0, res)
        self._maps[key] = ground_map
        while len(self._maps) > MAX_CACHED_MAPS:
            self._maps.popitem(last=False)
        return ground_map

    # --- baking a map -------------------------------------------------------------------------
    # Full-resolution work is fixed-point uint8 OpenCV arithmetic (128 = 1.0 for factors);
    # smooth fields are computed on a 16x coarser grid and upsampled, the fine texture comes
    # from one periodic tile per level, and float work is confined to the windows of shapes.

    def _bake(self, level: int, north0: float, east0: float, res: float) -> list[np.ndarray]:
        """The map's B, G, R uint8 planes."""
        p = self.params
        n_px = p.map_px
        north = north0 - np.arange(n_px) * res
        east = east0 + np.arange(n_px) * res
        planes = self._ground_planes(level, north0, east0, res)
        for d in self.distractors:
            self._stamp(planes, north, east, res, d.north_m, d.east_m, d.yaw_rad, d.radius_m,
                        d.sdf, (255.0 * d.shade,) * 3)
        m = p.marker
        self._stamp(planes, north, east, res, p.pad_north_m, p.pad_east_m, p.pad_yaw_rad,
                    m.sheet_side_m / math.sqrt(2.0) + res, m.sheet_sdf, tuple(SHEET_BGR))
        self._stamp(planes, north, east, res, p.pad_north_m, p.pad_east_m, p.pad_yaw_rad,
                    m.ring_outer_radius_m + res, m.figures_sdf, tuple(INK_BGR))
        light = self._light(north0, east0, north, east, res)
        return [cv2.multiply(plane, light, scale=1.0 / 128.0) for plane in planes]

    def _coarse_grid(self, north0: float, east0: float,
                     res: float) -> tuple[float, float, float, int]:
        """Origin, texel and size of the grid 16x coarser than a map, aligned so that an
        INTER_LINEAR resize by 16 puts its samples back at the right ground points."""
        shift = (COARSE - 1) / 2.0 * res
        return north0 - shift, east0 + shift, res * COARSE, self.params.map_px // COARSE

    def _upsample(self, coarse: np.ndarray) -> np.ndarray:
        n_px = self.params.map_px
        return cv2.resize(coarse, (n_px, n_px), interpolation=cv2.INTER_LINEAR)

    def _ground_planes(self, level: int, north0: float, east0: float,
                       res: float) -> list[np.ndarray]:
        """The bare ground's colour as three uint8 planes (B, G, R)."""
        p = self.params
        n_px = p.map_px
        if not p.ground_texture:
            return [np.full((n_px, n_px), round(v), np.uint8) for v in PLAIN_GROUND_BGR]
        seed = self._texture_seed
        n0c, e0c, rc, nc = self._coarse_grid(north0, east0, res)
        # Grass/soil patches and the coarse part of the brightness detail, world-anchored.
        patches = np.zeros((nc, nc), np.float32)
        for offset, spacing, weight in ((0, 7.0, 1.0), (1, 3.1, 0.5), (2, 1.3, 0.25)):
            if spacing >= 2.0 * rc:
                patches += weight * _value_noise(seed + offset, spacing, n0c, e0c, rc, nc)
        soil = self._upsample(np.clip((patches - 0.25) * 510.0, 0, 255).astype(np.uint8))
        detail = np.zeros((nc, nc), np.float32)
        for octave, spacing in self._detail_octaves(res):
            if spacing >= FINE_TILE_CUTOFF * res:
                detail += _detail_weight(spacing) * _value_noise(
                    seed + 10 + octave, spacing, n0c, e0c, rc, nc, DETAIL_PERIOD_CELLS)
        contrast = DETAIL_CONTRAST * p.texture_contrast
        coarse_shade = self._upsample(_to_factor_u8(1.0 + contrast * detail))
        shade = cv2.multiply(coarse_shade, self._fine_texture(level, north0, east0, res),
                             scale=1.0 / 128.0)
        planes = []
        for grass, dirt in zip(GRASS_BGR, SOIL_BGR):
            base = cv2.convertScaleAbs(soil, alpha=(dirt - grass) / 255.0, beta=float(grass))
            planes.append(cv2.multiply(base, shade, scale=1.0 / 128.0))
        return planes

    def _detail_octaves(self, res: float) -> list[tuple[int, float]]:
        """(index, spacing) of the brightness-detail octaves a map of texel ``res`` shows:
        spacings finest * 2**index from two texels (finer would alias) to DETAIL_TOP_M."""
        finest = self.params.finest_m_px
        first = max(0, math.ceil(math.log2(2.0 * res / finest) - 1e-9))
        last = math.floor(math.log2(DETAIL_TOP_M / finest) + 1e-9)
        return [(i, finest * 2.0 ** i) for i in range(first, last + 1)]

    def _fine_texture(self, level: int, north0: float, east0: float, res: float) -> np.ndarray:
        """The fine brightness grain (octaves under 64 texels) for one map, as a uint8 factor.

        Every detail octave is periodic in the world (DETAIL_PERIOD_CELLS lattice cells), so a
        level's octaves under 64 texels tile a square of half the map exactly; one such tile
        per level, placed at the map's world phase, gives the same grain as evaluating them.
        """
        tile = self._fine_tiles.get(level)
        size = self.params.map_px // 2
        if tile is None:
            detail = np.zeros((size, size), np.float32)
            for octave, spacing in self._detail_octaves(res):
                texels = round(spacing / res)
                if texels < FINE_TILE_CUTOFF:
                    period = _periodic_noise(self._texture_seed + 10 + octave,
                                             DETAIL_PERIOD_CELLS, texels)
                    reps = size // period.shape[0]
                    detail += _detail_weight(spacing) * np.tile(period, (reps, reps))
            tile = _to_factor_u8(1.0 + DETAIL_CONTRAST * self.params.texture_contrast * detail)
            self._fine_tiles[level] = tile
        row0, col0 = round(-north0 / res) % size, round(east0 / res) % size
        return np.tile(np.roll(tile, (-row0, -col0), axis=(0, 1)), (2, 2))

    def _stamp(self, planes: list[np.ndarray], north: np.ndarray, east: np.ndarray, res: float,
               c_north: float, c_east: float, yaw: float, radius: float,
               sdf: Callable[[np.ndarray, np.ndarray], np.ndarray],
               colour: tuple[float, float, float]) -> None:
        """Blend ``colour`` over the map where the shape given by ``sdf`` (in its own frame
        centred at (c_north, c_east), x along ``yaw``) covers it."""
        window = _window(north, east, c_north, c_east, radius)
        if window is None:
            return
        rows, cols = window
        a = _coverage_in_window(north[rows] - c_north, east[cols] - c_east, yaw, sdf, res)
        keep = 1.0 - a
        for plane, value in zip(planes, colour):
            blended = plane[rows, cols] * keep + a * np.float32(value)
            plane[rows, cols] = cv2.convertScaleAbs(blended)  # rounds and saturates

    def _light(self, north0: float, east0: float, north: np.ndarray, east: np.ndarray,
               res: float) -> np.ndarray:
        """Illumination as a uint8 factor: a broad gradient and the soft shadows. Shadows whose
        penumbra spans two coarse cells are drawn on the coarse grid, others in their windows
        at full resolution."""
        p = self.params
        n0c, e0c, rc, nc = self._coarse_grid(north0, east0, res)
        north_c, east_c = n0c - np.arange(nc) * rc, e0c + np.arange(nc) * rc
        c, s = math.cos(self._light_dir_rad), math.sin(self._light_dir_rad)
        along = (c * north_c[:, None] + s * east_c[None, :]) / GRADIENT_HALF_SPAN_M
        coarse = 1.0 + 0.5 * p.lighting_gradient * np.clip(along, -1.0, 1.0)
        sharp = []
        for sh in self.shadows:
            if sh.penumbra_m >= 2.0 * rc:
                _shade_by(coarse, north_c, east_c, sh)
            else:
                sharp.append(sh)
        light = self._upsample(_to_factor_u8(coarse))
        for sh in sharp:
            window = _shadow_window(north, east, sh)
            if window is None:
                continue
            # A penumbra is smooth: sample it every ``step`` texels and interpolate.
            step = max(1, min(COARSE, 2 ** math.floor(math.log2(sh.penumbra_m / (2.0 * res)))))
            rows, cols = window
            sub_n, sub_e = north[rows][::step], east[cols][::step]
            factor = np.ones((len(sub_n), len(sub_e)))
            _shade_by(factor, sub_n, sub_e, sh)
            shape = (cols.stop - cols.start, rows.stop - rows.start)
            full = cv2.resize(_to_factor_u8(factor), shape, interpolation=cv2.INTER_LINEAR)
            light[window] = cv2.multiply(light[window], full, scale=1.0 / 128.0)
        return light

    # --- the scene's random layout ------------------------------------------------------------

    def _place_distractors(self, rng: np.random.Generator) -> list[Distractor]:
        p = self.params
        m = p.marker
        keep_out = m.sheet_side_m / math.sqrt(2.0) + 0.3
        out: list[Distractor] = []
        side = m.square_side_m
        for _ in range(p.distractors):
            kind = str(rng.choice(["disc", "box", "ring", "blob", "box"]))
            if kind == "disc":
                a, b = rng.uniform(0.45, 1.4) * side / 2, 0.0
            elif kind == "box":
                a = rng.uniform(0.6, 1.4) * side / 2
                b = a * rng.uniform(1.0, 2.8)
            elif kind == "ring":
                a = rng.uniform(0.35, 1.0) * m.ring_outer_radius_m
                b = rng.uniform(0.6, 1.3) * (m.ring_outer_radius_m - m.ring_inner_radius_m)
            else:
                a = rng.uniform(0.5, 1.5) * side
                b = a * rng.uniform(0.3, 1.0)
            d = Distractor(kind, 0.0, 0.0, float(rng.uniform(0, 2 * math.pi)), float(a),
                           float(b), float(rng.uniform(0.03, 0.22)))
            radius = float(np.sqrt(rng.uniform((keep_out + d.radius_m) ** 2,
                                               max(p.distractor_radius_m,
                                                   keep_out + d.radius_m + 0.1) ** 2)))
            bearing = float(rng.uniform(0, 2 * math.pi))
            out.append(replace(d, north_m=p.pad_north_m + radius * math.cos(bearing),
                               east_m=p.pad_east_m + radius * math.sin(bearing)))
        return out

    def _place_shadows(self, rng: np.random.Generator) -> list[Shadow]:
        p = self.params
        out = []
        for _ in range(p.shadows):
            radius = float(rng.uniform(0.0, p.distractor_radius_m))
            bearing = float(rng.uniform(0, 2 * math.pi))
            a = float(rng.uniform(1.0, 4.0))
            out.append(Shadow(p.pad_north_m + radius * math.cos(bearing),
                              p.pad_east_m + radius * math.sin(bearing),
                              float(rng.uniform(0, 2 * math.pi)), a,
                              a * float(rng.uniform(0.3, 0.8)),
                              p.shadow_strength * float(rng.uniform(0.6, 1.0)),
                              float(rng.uniform(0.1, 0.4)),
                              tuple((float(rng.uniform(0.0, 0.25 / k)),
                                     float(rng.uniform(0, 2 * math.pi))) for k in range(2, 5))))
        return out


class _FrameEffects:
    """Per-frame image-space degradations, precomputed once per frame size: lens vignetting,
    optional blur, and Gaussian sensor noise from a pre-drawn tile shifted by a seeded offset."""

    NOISE_MARGIN = 48

    def __init__(self, params: WorldParams, shape: tuple[int, ...],
                 rng: np.random.Generator) -> None:
        self.blur_sigma = params.blur_sigma_px
        h, w = shape[:2]
        self.gain = None
        if params.vignetting > 0:
            yy, xx = np.mgrid[0:h, 0:w].astype(np.float32)
            r2 = ((xx - (w - 1) / 2) ** 2 + (yy - (h - 1) / 2) ** 2) / (((w - 1) / 2) ** 2
                                                                      + ((h - 1) / 2) ** 2)
            gain = np.round(255.0 * (1.0 - params.vignetting * r2)).astype(np.uint8)
            self.gain = gain if len(shape) == 2 else np.repeat(gain[:, :, None], shape[2], 2)
        self.noise_pos = self.noise_neg = None
        if params.noise_std > 0:
            m = self.NOISE_MARGIN
            noise = np.round(rng.normal(0.0, params.noise_std, (h + m, w + m) + tuple(shape[2:])))
            self.noise_pos = np.clip(noise, 0, 255).astype(np.uint8)
            self.noise_neg = np.clip(-noise, 0, 255).astype(np.uint8)

    def apply(self, frame: np.ndarray, rng: np.random.Generator) -> np.ndarray:
        if self.gain is not None:
            cv2.multiply(frame, self.gain, dst=frame, scale=1.0 / 255.0)
        if self.blur_sigma > 0:
            cv2.GaussianBlur(frame, (0, 0), self.blur_sigma, dst=frame)
        if self.noise_pos is not None:
            h, w = frame.shape[:2]
            dy, dx = rng.integers(0, self.NOISE_MARGIN + 1, size=2)
            cv2.add(frame, self.noise_pos[dy:dy + h, dx:dx + w], dst=frame)
            cv2.subtract(frame, self.noise_neg[dy:dy + h, dx:dx + w], dst=frame)
        return frame


def _shade(bgr: tuple[int, int, int], gray: bool) -> tuple[int, ...]:
    if gray:
        b, g, r = bgr
        return (int(round(0.114 * b + 0.587 * g + 0.299 * r)),)
    return bgr


def _ellipse_sdf(x: np.ndarray, y: np.ndarray, a: float, b: float) -> np.ndarray:
    """An approximate signed distance to an ellipse (exact on the axes; fine for soft shapes)."""
    return (np.hypot(x / a, y / b) - 1.0) * min(a, b)


def _detail_weight(spacing_m: float) -> float:
    """Amplitude of a detail octave: slowly falling towards fine scales (a pinkish spectrum)."""
    return (spacing_m / DETAIL_TOP_M) ** 0.12


def _to_factor_u8(factor: np.ndarray) -> np.ndarray:
    """A multiplicative factor as uint8 fixed point, 128 = 1.0 (so up to about 2.0)."""
    return np.clip(np.round(factor * 128.0), 0, 255).astype(np.uint8)


# The pad's coverage of a map window, kept across maps and worlds (trials) in this process:
# maps are texel-aligned, so at each level the pad sits at the same sub-texel place in every
# map that holds it whole, and the same marker gives the same window to the bit.
_COVERAGE_CACHE: OrderedDict[tuple, np.ndarray] = OrderedDict()
_COVERAGE_CACHED = 16  # windows: the sheet and the figures at each level, with room to spare


def _coverage_in_window(dn: np.ndarray, de: np.ndarray, yaw: float,
                        sdf: Callable[[np.ndarray, np.ndarray], np.ndarray],
                        res: float) -> np.ndarray:
    """Coverage (float32, 0..1) of the shape ``sdf`` (in its own frame, x along ``yaw``) over
    the grid of offsets ``dn`` x ``de`` [m] from its centre. Shapes of a frozen marker (bound
    methods of a hashable object) are cached; a distractor, different in every world, is not."""
    owner = getattr(sdf, "__self__", None)
    key = None
    if isinstance(owner, MarkerParams):
        key = (sdf.__func__, owner, res, yaw, len(dn), len(de), float(dn[0]), float(de[0]))
        cached = _COVERAGE_CACHE.get(key)
        if cached is not None:
            _COVERAGE_CACHE.move_to_end(key)
            return cached
    c, s = math.cos(yaw), math.sin(yaw)
    dn, de = dn[:, None], de[None, :]
    a = coverage(sdf(c * dn + s * de, -s * dn + c * de), res).astype(np.float32)
    if key is not None:
        a.setflags(write=False)
        _COVERAGE_CACHE[key] = a
        while len(_COVERAGE_CACHE) > _COVERAGE_CACHED:
            _COVERAGE_CACHE.popitem(last=False)
    return a


def _window(north: np.ndarray, east: np.ndarray, c_north: float, c_east: float,
            radius: float) -> tuple[slice, slice] | None:
    """Rows and columns of a map within ``radius`` of a point (north decreases with rows)."""
    r0 = int(np.searchsorted(-north, -(c_north + radius)))
    r1 = int(np.searchsorted(-north, -(c_north - radius), side="right"))
    c0 = int(np.searchsorted(east, c_east - radius))
    c1 = int(np.searchsorted(east, c_east + radius, side="right"))
    if r0 >= r1 or c0 >= c1:
        return None
    return slice(r0, r1), slice(c0, c1)


def _periodic_noise(seed: int, cells: int, texels: int) -> np.ndarray:
    """Value noise on a torus of ``cells`` lattice cells of ``texels`` each (cubic)."""
    jj, ii = np.mgrid[0:cells, 0:cells]
    lattice = np.pad(_hash_uniform(ii, jj, seed), 2, mode="wrap")
    size = cells * texels
    to_lattice = np.array([[1.0 / texels, 0.0, 2.0], [0.0, 1.0 / texels, 2.0]])
    return cv2.warpAffine(lattice, to_lattice, (size, size),
                          flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP)


def _shadow_window(north: np.ndarray, east: np.ndarray,
                   shadow: Shadow) -> tuple[slice, slice] | None:
    # Lobes reach at most 1.6 times the semi-axis.
    return _window(north, east, shadow.north_m, shadow.east_m,
                   max(shadow.semi_a_m, shadow.semi_b_m) * 1.6 + shadow.penumbra_m)


def _shade_by(factor: np.ndarray, north: np.ndarray, east: np.ndarray, shadow: Shadow) -> None:
    """Multiply ``factor`` (on the grid ``north`` x ``east``) by one shadow, in its window."""
    window = _shadow_window(north, east, shadow)
    if window is None:
        return
    rows, cols = window
    dn = (north[rows] - shadow.north_m)[:, None]
    de = (east[cols] - shadow.east_m)[None, :]
    c, s = math.cos(shadow.yaw_rad), math.sin(shadow.yaw_rad)
    sdf = _lobed_sdf(c * dn + s * de, -s * dn + c * de, shadow.semi_a_m, shadow.semi_b_m,
                     shadow.lobes)
    factor[rows, cols] *= 1.0 - shadow.strength * coverage(sdf, shadow.penumbra_m)


def _lobed_sdf(x: np.ndarray, y: np.ndarray, a: float, b: float,
               lobes: tuple[tuple[float, float], ...]) -> np.ndarray:
    """An ellipse whose radius wobbles with the angle (harmonics 2, 3, ...): a canopy's outline."""
    if not lobes:
        return _ellipse_sdf(x, y, a, b)
    angle = np.arctan2(y * a, x * b)
    wobble = 1.0 + sum(amp * np.cos((k + 2) * angle + phase)
                       for k, (amp, phase) in enumerate(lobes))
    return (np.hypot(x / a, y / b) / wobble - 1.0) * min(a, b)


def _apply_h(h: np.ndarray, pts: np.ndarray) -> np.ndarray:
    q = np.column_stack([pts, np.ones(len(pts))]) @ h.T
    return q[:, :2] / q[:, 2:3]


def _ground_sample_m(g_from_i: np.ndarray, pts: np.ndarray) -> np.ndarray:
    """Metres of ground per pixel (square root of the local area scale) at image points."""
    p0 = _apply_h(g_from_i, pts)
    du = _apply_h(g_from_i, pts + [1.0, 0.0]) - p0
    dv = _apply_h(g_from_i, pts + [0.0, 1.0]) - p0
    return np.sqrt(np.abs(du[:, 0] * dv[:, 1] - du[:, 1] * dv[:, 0]))


def _in_polygon(point: np.ndarray, poly: np.ndarray) -> bool:
    return cv2.pointPolygonTest(poly.astype(np.float32), (float(point[0]), float(point[1])),
                                False) >= 0


def _clip_polygon(poly: np.ndarray, coeffs: np.ndarray, threshold: float) -> np.ndarray:
    """The part of a convex polygon (image points) where a*u + b*v + c >= threshold."""
    value = poly @ coeffs[:2] + coeffs[2] - threshold
    out = []
    n = len(poly)
    for i in range(n):
        p, q = poly[i], poly[(i + 1) % n]
        vp, vq = value[i], value[(i + 1) % n]
        if vp >= 0:
            out.append(p)
        if (vp >= 0) != (vq >= 0):
            out.append(p + (q - p) * (vp / (vp - vq)))
    return np.array(out).reshape(-1, 2)


def _hash_uniform(i: np.ndarray, j: np.ndarray, seed: int) -> np.ndarray:
    """Reproducible uniform values in [-1, 1) for integer lattice points (splitmix64 mixing)."""
    x = (i.astype(np.int64).view(np.uint64) * np.uint64(0x9E3779B97F4A7C15)
         ^ j.astype(np.int64).view(np.uint64) * np.uint64(0xC2B2AE3D27D4EB4F)
         ^ np.uint64(seed & 0xFFFFFFFFFFFFFFFF))
    x ^= x >> np.uint64(30)
    x *= np.uint64(0xBF58476D1CE4E5B9)
    x ^= x >> np.uint64(27)
    x *= np.uint64(0x94D049BB133111EB)
    x ^= x >> np.uint64(31)
    return ((x >> np.uint64(11)).astype(np.float64) * (2.0 / 2**53) - 1.0).astype(np.float32)


def _value_noise(seed: int, spacing_m: float, north0: float, east0: float, res: float,
                 n_px: int, period_cells: int | None = None) -> np.ndarray:
    """Smooth noise anchored to the world: hashed values on a ``spacing_m`` lattice (periodic
    every ``period_cells`` cells if given), cubic interpolation onto the map's pixels (so every
    map and level sees the same field)."""
    # Lattice coordinates: column = east / spacing, row = -north / spacing.
    i0 = math.floor(east0 / spacing_m) - 2
    j0 = math.floor(-north0 / spacing_m) - 2
    count = int(math.ceil(n_px * res / spacing_m)) + 5
    jj, ii = np.mgrid[j0:j0 + count, i0:i0 + count]
    if period_cells is not None:
        ii, jj = ii % period_cells, jj % period_cells
    lattice = _hash_uniform(ii, jj, seed)
    scale = res / spacing_m
    map_to_lattice = np.array([[scale, 0.0, east0 / spacing_m - i0],
                               [0.0, scale, -north0 / spacing_m - j0]])
    return cv2.warpAffine(lattice, map_to_lattice, (n_px, n_px),
                          flags=cv2.INTER_CUBIC | cv2.WARP_INVERSE_MAP,
                          borderMode=cv2.BORDER_REFLECT)
