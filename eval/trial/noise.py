"""Depth noise of the Kinect v2 (time of flight), applied to a rendered metric depth image.

``KinectV2Noise`` follows the empirical model of Fankhauser et al., "Kinect v2 for mobile robot
navigation: evaluation and modeling" (ICAR 2015): the axial noise grows with the distance z (m)
and the angle theta between the surface normal and the ray,

    sigma_z(z, theta) = 1.5 - 0.5 z + 0.3 z^2 + 0.1 z^1.5 theta^2 / (pi/2 - theta)^2   [mm],

1.53 mm on the table at 1.72 m. What a time-of-flight camera adds on top, each part a field with
its source or, where no number is published, said to be a model choice:

- lateral noise: each pixel reads the depth of a neighbour displaced by N(0, sigma_L) pixels
  (sigma_L 0.8 px, Nguyen et al. 2012's lateral model at normal incidence; the Kinect v2's own
  figure is not reproduced here);
- flying (mixed) pixels at depth discontinuities: the pixel averages foreground and background,
  at a uniform mix (model choice for their share; libfreenect2's edge-aware filter removes part);
- drop-out at grazing angles, rising from ``grazing_start_deg`` to none returned at
  ``grazing_end_deg`` (model choice; the axial model itself diverges as theta reaches 90 deg);
- drop-out by return strength: the returned amplitude falls as reflectivity * cos(theta) / z^2,
  and a pixel whose amplitude is below ``min_amplitude`` returns nothing with the missing
  share as its probability (model choice of the threshold; reflectivity per object, e.g. the
  black gloves low, see ``mjcf.library``);
- 1 mm depth steps (the sensor reports millimetres).
"""

from __future__ import annotations

import functools
import math
from dataclasses import dataclass, field

import numpy as np

from graspgen.cloud import Intrinsics


@dataclass(frozen=True)
class KinectV2Noise:
    """Kinect v2 depth noise (see the module docstring); every coefficient a documented field."""

    axial_mm: tuple[float, float, float, float] = field(
        default=(1.5, -0.5, 0.3, 0.1),
        metadata={"help": "Fankhauser et al. 2015: sigma_z = a + b z + c z^2 + d z^1.5 "
                  "theta^2/(pi/2 - theta)^2 mm"},
    )  # fmt: skip
    lateral_px: float = field(
        default=0.8, metadata={"help": "lateral noise sigma (px), Nguyen et al. 2012"}
    )
    edge_jump: float = field(
        default=0.02, metadata={"help": "depth step to a neighbour that marks an edge (m)"}
    )
    flying_fraction: float = field(
        default=0.5, metadata={"help": "share of edge pixels that read a foreground/background mix"}
    )
    edge_dropout: float = field(
        default=0.25, metadata={"help": "share of the other edge pixels that return no depth"}
    )
    grazing_start_deg: float = field(
        default=75.0, metadata={"help": "incidence angle where grazing drop-out starts (deg)"}
    )
    grazing_end_deg: float = field(
        default=85.0, metadata={"help": "incidence angle beyond which nothing returns (deg)"}
    )
    min_amplitude: float = field(
        default=0.05,
        metadata={"help": "return strength reflectivity cos(theta) / z^2 (1/m^2) below which "
                  "pixels drop out in proportion"},
    )  # fmt: skip
    quantisation: float = field(default=0.001, metadata={"help": "depth step (m)"})

    needs_reflectivity = True

    def axial_sigma(self, z: np.ndarray, theta: np.ndarray) -> np.ndarray:
        """Axial standard deviation (m) at distance ``z`` (m) and incidence ``theta`` (rad)."""
        a, b, c, d = self.axial_mm
        theta = np.minimum(theta, math.radians(89.0))
        # z^1.5 as z sqrt(z): a tenth of a general power's time (6 ms a view in float64)
        grazing = d * (z * np.sqrt(z)) * theta**2 / (np.pi / 2 - theta) ** 2
        return (a + b * z + c * z**2 + grazing) * 1e-3

    def apply(
        self,
        depth: np.ndarray,
        rng: np.random.Generator,
        intrinsics: Intrinsics,
        reflectivity: np.ndarray | float = 1.0,
    ) -> np.ndarray:
        """A noisy copy of a metric depth image; dropped pixels are NaN.

        Args:
            depth: (H, W) depth along the optical axis (m).
            rng: the view's random generator.
            intrinsics: the image's pinhole intrinsics (for the rays and normals).
            reflectivity: (H, W) or scalar near-infrared reflectivity in [0, 1].
        """
        # In float32, the rendered depth's own precision (0.1 um at 1.7 m, against the model's
        # millimetres): half the time of float64 a view, the noise's shares all the same.
        clean = np.asarray(depth, dtype=np.float32)
        cosine = incidence_cosines(clean, intrinsics)
        theta = np.arccos(cosine)
        noisy = _displaced(clean, rng, self.lateral_px)
        axial = rng.standard_normal(noisy.shape, dtype=np.float32) * self.axial_sigma(noisy, theta)
        noisy = noisy + axial
        # The edge and loss draws are made only where they can change a pixel (under 2 % of
        # a view of the built-ins), not one per pixel: each pixel's outcome keeps its odds.
        edges, far = _edges(clean, self.edge_jump)
        edge = np.flatnonzero(edges)
        draw = rng.random(edge.size, dtype=np.float32)
        flying = edge[draw < self.flying_fraction]
        mix = rng.random(flying.size, dtype=np.float32)
        noisy.flat[flying] = mix * noisy.flat[flying] + (1 - mix) * far.flat[flying]
        flies_or_drops = self.flying_fraction + self.edge_dropout
        dropped = edge[(draw >= self.flying_fraction) & (draw < flies_or_drops)]
        start, end = math.radians(self.grazing_start_deg), math.radians(self.grazing_end_deg)
        grazing = np.clip((theta - start) / max(end - start, 1e-9), 0.0, 1.0)
        amplitude = (
            np.asarray(reflectivity, dtype=np.float32) * cosine / np.maximum(clean, 1e-6) ** 2
        )
        weak = np.clip(1.0 - amplitude / self.min_amplitude, 0.0, 1.0)
        chance = np.maximum(grazing, weak).ravel()
        exposed = np.flatnonzero(chance > 0)
        lost = exposed[rng.random(exposed.size) < chance[exposed]]
        if self.quantisation > 0:
            noisy = np.round(noisy / self.quantisation) * self.quantisation
        noisy.flat[dropped] = np.nan
        noisy.flat[lost] = np.nan
        noisy[~np.isfinite(clean)] = np.nan
        return noisy


@dataclass(frozen=True)
class SimpleNoise:
    """The first placeholder: axial noise growing with depth, 1 mm steps, dropped edge pixels."""

    sigma_base: float = field(default=0.001, metadata={"help": "axial noise at 0.5 m (m)"})
    sigma_growth: float = field(
        default=0.001, metadata={"help": "axial noise growth per (m beyond 0.5 m)^2 (m)"}
    )
    quantisation: float = field(default=0.001, metadata={"help": "depth step (m)"})
    edge_jump: float = field(
        default=0.02, metadata={"help": "depth step to a neighbour that marks an edge (m)"}
    )
    edge_dropout: float = field(
        default=0.5, metadata={"help": "probability that an edge pixel returns no depth"}
    )

    needs_reflectivity = False

    def apply(
        self,
        depth: np.ndarray,
        rng: np.random.Generator,
        intrinsics: Intrinsics | None = None,
        reflectivity: np.ndarray | float = 1.0,
    ) -> np.ndarray:
        """A noisy copy of a metric depth image; dropped pixels are NaN."""
        noisy = depth.astype(np.float64, copy=True)
        sigma = self.sigma_base + self.sigma_growth * (noisy - 0.5) ** 2
        noisy += rng.standard_normal(noisy.shape) * sigma
        if self.quantisation > 0:
            noisy = np.round(noisy / self.quantisation) * self.quantisation
        if self.edge_dropout > 0:
            edges, _ = _edges(depth, self.edge_jump)
            noisy[edges & (rng.random(noisy.shape) < self.edge_dropout)] = np.nan
        return noisy.astype(np.float32)


Noise = KinectV2Noise | SimpleNoise
NOISE_MODELS = {"kinect_v2": KinectV2Noise, "simple": SimpleNoise}


def make_noise(name: str) -> Noise | None:
    """The noise model of a run's ``noise`` field ("none": no noise)."""
    return None if name == "none" else NOISE_MODELS[name]()


def incidence_angles(depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(H, W) angle (rad) between each pixel's ray and the surface normal from the depth image
    (``incidence_cosines``)."""
    return np.arccos(incidence_cosines(depth, intrinsics))


def incidence_cosines(depth: np.ndarray, intrinsics: Intrinsics) -> np.ndarray:
    """(H, W) cosine, in [0, 1], of the angle between each pixel's ray and the surface normal
    from the depth image (0 where no normal is found), in the depth's float precision.

    The normal is the cross product of the back-projected image's differences along the rows and
    the columns, each taken towards the neighbour nearer in depth: a pixel on the rim of a step
    takes its own surface's slope, not the gap's.
    """
    # With the ray r = ((u - cx) / fx, (v - cy) / fy, 1) and the point z r, the difference to
    # the neighbour along the columns is dz r + (z' / fx, 0, 0) (z' the neighbour's depth),
    # along the rows dz r + (0, z' / fy, 0). Their cross product, divided by z' z'' / fx fy,
    # is (-gx, -gy, 1 + gx rx + gy ry) with gx = fx dz / z', gy = fy dz / z'', and its dot
    # product with the ray is 1: the cosine is 1 / (|that| |r|). One pass a term instead of
    # the points' three coordinates differenced and crossed (two fifths of the time).
    height, width = depth.shape
    ray_x = (np.arange(width, dtype=depth.dtype) - intrinsics.cx) / intrinsics.fx
    ray_y = (np.arange(height, dtype=depth.dtype)[:, None] - intrinsics.cy) / intrinsics.fy
    gx = intrinsics.fx * _slope_to_nearer(depth, 1)
    gy = intrinsics.fy * _slope_to_nearer(depth, 0)
    with np.errstate(invalid="ignore"):  # a zero depth's infinite slopes
        tilt = 1.0 + gx * ray_x + gy * ray_y
        cosine = 1.0 / np.sqrt((gx * gx + gy * gy + tilt * tilt) * (1.0 + ray_x**2 + ray_y**2))
    return np.clip(np.nan_to_num(cosine), 0.0, 1.0)


def _slope_to_nearer(depth: np.ndarray, axis: int) -> np.ndarray:
    """dz / z' to the forward or backward neighbour along ``axis``, whichever is nearer in
    depth (forward on a tie; z' the neighbour's depth; NaN where neither has a depth)."""
    step = np.diff(depth, axis=axis)
    with np.errstate(invalid="ignore", divide="ignore"):
        forward = step / depth[_along(axis, 1, None)]
        backward = step / depth[_along(axis, 0, -1)]
    slope = np.empty_like(depth)
    # the image's first and last rows (columns) have one neighbour each
    slope[_along(axis, 0, 1)] = forward[_along(axis, 0, 1)]
    slope[_along(axis, -1, None)] = backward[_along(axis, -1, None)]
    size = np.abs(step)
    # a neighbour without depth (NaN) is never the nearer one while the other has a depth
    ahead, behind = size[_along(axis, 1, None)], size[_along(axis, 0, -1)]
    inner = slope[_along(axis, 1, -1)]
    inner[...] = backward[_along(axis, 0, -1)]
    np.copyto(inner, forward[_along(axis, 1, None)], where=(ahead <= behind) | np.isnan(behind))
    return slope


def _along(axis: int, start: int | None, stop: int | None) -> tuple[slice, slice]:
    """The index of rows (``axis`` 0) or columns (1) ``start`` to ``stop`` of an image."""
    part = slice(start, stop)
    return (part, slice(None)) if axis == 0 else (slice(None), part)


def _displaced(depth: np.ndarray, rng: np.random.Generator, sigma_px: float) -> np.ndarray:
    """Each pixel reads the depth at a neighbour offset by rounded N(0, sigma_px) pixels."""
    if sigma_px <= 0:
        return depth.copy()
    height, width = depth.shape
    offsets = _rounded_normal_table(sigma_px)
    draws = rng.integers(0, offsets.size, (2, height, width), dtype=np.uint16)
    rows = np.arange(height)[:, None] + offsets[draws[0]]
    cols = np.arange(width) + offsets[draws[1]]
    flat = np.clip(rows, 0, height - 1) * width + np.clip(cols, 0, width - 1)
    return depth.take(flat)


@functools.cache
def _rounded_normal_table(sigma: float) -> np.ndarray:
    """2^16 integers whose shares are those of rint(N(0, sigma)), each to the nearest 2^-16.

    An offset is one table entry drawn uniformly: a third of the time of a normal draw rounded.
    An offset rarer than 2^-16 may go undrawn (beyond 3 px at 0.8 px: 1 pixel in 80,000).
    """
    size = 1 << 16
    reach = int(np.ceil(8 * sigma)) + 1
    offsets = np.arange(-reach, reach + 1)
    edges = (np.append(offsets, reach + 1) - 0.5) / (sigma * np.sqrt(2))
    cumulative = 0.5 * (1 + np.vectorize(math.erf)(edges))
    shares = np.diff(cumulative) / (cumulative[-1] - cumulative[0])
    # largest remainders: the counts sum to the table's size and each is within one of its due
    due = shares * size
    counts = np.floor(due).astype(int)
    counts[np.argsort(counts - due)[: size - counts.sum()]] += 1
    return np.repeat(offsets, counts).astype(np.int16)


def _edges(depth: np.ndarray, jump: float) -> tuple[np.ndarray, np.ndarray]:
    """Pixels next to a depth step over ``jump``, and the depth across the largest such step
    (the first of the neighbours above, below, left, right where steps tie; a neighbour without
    depth makes no step; the depth is undefined where there is no step)."""
    padded = np.pad(depth, 1, mode="edge")
    centre = padded[1:-1, 1:-1]
    largest, far = np.zeros_like(depth), np.empty_like(depth)
    for neighbour in (padded[:-2, 1:-1], padded[2:, 1:-1], padded[1:-1, :-2], padded[1:-1, 2:]):
        step = np.abs(neighbour - centre)
        larger = step > largest  # False where NaN
        np.copyto(largest, step, where=larger)
        np.copyto(far, neighbour, where=larger)
    return largest > jump, far
