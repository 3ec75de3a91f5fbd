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
        clean = np.ascontiguousarray(depth, dtype=np.float32)
        height, width = clean.shape
        cosine = incidence_cosines(clean, intrinsics)
        theta = np.arccos(cosine)  # NumPy's, as before the loops: their arithmetic has no arccos
        if self.lateral_px > 0:
            offsets = _rounded_normal_table(self.lateral_px).astype(np.intp)
            draws = rng.integers(0, offsets.size, (2, height, width), dtype=np.uint16)
        else:
            offsets, draws = np.zeros(1, np.intp), np.zeros((2, height, width), np.uint16)
        normals = rng.standard_normal((height, width), dtype=np.float32)
        reflectivity = np.broadcast_to(np.asarray(reflectivity, dtype=np.float32), clean.shape)
        start, end = math.radians(self.grazing_start_deg), math.radians(self.grazing_end_deg)
        model = np.array(
            [*self.axial_mm, math.radians(89.0), np.pi / 2, 1e-3, self.edge_jump, start,
             max(end - start, 1e-9), self.min_amplitude, self.quantisation, 1e-6],
            dtype=np.float32,
        )  # fmt: skip
        noisy = np.empty_like(clean)
        # (pixel, depth across, value) of each edge pixel; (pixel, chance) of each that may drop
        edges, losses = np.empty((3, clean.size)), np.empty((2, clean.size))
        from eval.trial import pixel_loops  # numba: where views are made (see incidence_cosines)

        listed_edges, listed_losses = pixel_loops.kinect_pixels(
            clean, theta, cosine, draws, offsets, normals, reflectivity, model, noisy, edges, losses
        )
        # The edge and loss draws are made only where they can change a pixel (under 2 % of
        # a view of the built-ins), not one per pixel: each pixel's outcome keeps its odds.
        edge = edges[0, :listed_edges].astype(np.intp)
        draw = rng.random(edge.size, dtype=np.float32)
        flies = draw < self.flying_fraction
        mix = rng.random(int(flies.sum()), dtype=np.float32)
        value, far = (edges[k, :listed_edges][flies].astype(np.float32) for k in (2, 1))
        flown = mix * value + (1 - mix) * far
        if self.quantisation > 0:
            flown = np.round(flown / self.quantisation) * self.quantisation
        noisy.flat[edge[flies]] = flown
        flies_or_drops = self.flying_fraction + self.edge_dropout
        dropped = edge[(draw >= self.flying_fraction) & (draw < flies_or_drops)]
        exposed = losses[0, :listed_losses].astype(np.intp)
        lost = exposed[rng.random(exposed.size) < losses[1, :listed_losses]]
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
    # product with the ray is 1: the cosine is 1 / (|that| |r|), a pixel at a time
    # (``pixel_loops.incidence_cosines_into``).
    # numba imported where views are made, not in every process that imports this module (a
    # run's main process, which plans nothing, spent 0.6 s of its start on it)
    from eval.trial import pixel_loops

    depth = np.ascontiguousarray(depth)
    height, width = depth.shape
    ray_x = (np.arange(width, dtype=depth.dtype) - intrinsics.cx) / intrinsics.fx
    ray_y = (np.arange(height, dtype=depth.dtype) - intrinsics.cy) / intrinsics.fy
    cosine = np.empty_like(depth)
    pixel_loops.incidence_cosines_into(
        depth, ray_x, ray_y, depth.dtype.type(intrinsics.fx), depth.dtype.type(intrinsics.fy),
        cosine,
    )  # fmt: skip
    return cosine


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
