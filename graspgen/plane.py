"""Vectorised RANSAC fit of the dominant plane, refined by least squares on its inliers."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspgen.errors import InsufficientPointsError, NoPlaneError

_SCORE_SAMPLE = 1024
# Hypotheses scored per matrix product: 1024 x 4096 distances, 32 MB, however many are drawn
# (all at once, ransac_iterations=100000 asked for 800 MB per planning process).
_HYPOTHESES_AT_ONCE = 4096
_UP = np.array([0.0, 0.0, 1.0])


@dataclass(frozen=True)
class Plane:
    """The plane ``normal . p = offset``, normal of unit length and pointing up (z >= 0)."""

    normal: np.ndarray
    offset: float

    def signed_distance(self, points: np.ndarray) -> np.ndarray:
        """Height of each point above the plane (negative below)."""
        return points @ self.normal - self.offset

    def project(self, points: np.ndarray) -> np.ndarray:
        """Orthogonal projection of the points onto the plane."""
        return points - np.outer(self.signed_distance(points), self.normal)


def fit_plane(
    points: np.ndarray,
    threshold: float,
    iterations: int = 128,
    min_fraction: float = 0.05,
    seed: int = 0,
) -> tuple[Plane, np.ndarray]:
    """Fits the plane holding most points within ``threshold``.

    All hypotheses are scored at once on a fixed random subset of the cloud; the winner is refined
    by a least-squares fit to its inliers in the whole cloud. Same seed, same cloud, same plane.

    Returns:
        The plane and the boolean inlier mask over ``points``.

    Raises:
        InsufficientPointsError: fewer than 3 points.
        NoPlaneError: no plane holds ``min_fraction`` of the points.
    """
    if len(points) < 3:
        raise InsufficientPointsError(f"a plane needs at least 3 points, got {len(points)}")
    rng = np.random.default_rng(seed)
    triples = points[rng.integers(0, len(points), size=(iterations, 3))]
    normals = np.cross(triples[:, 1] - triples[:, 0], triples[:, 2] - triples[:, 0])
    norms = np.linalg.norm(normals, axis=1)
    valid = norms > 1e-12
    if not np.any(valid):
        raise NoPlaneError("all points are collinear or coincide: no plane can be fitted")
    normals = normals[valid] / norms[valid, None]
    offsets = np.einsum("ij,ij->i", normals, triples[valid, 0])
    sample = points[rng.integers(0, len(points), size=min(len(points), _SCORE_SAMPLE))]
    step = _HYPOTHESES_AT_ONCE
    scores = np.concatenate(
        [
            _scores(sample, normals[i : i + step], offsets[i : i + step], threshold)
            for i in range(0, len(normals), step)
        ]
    )
    best = int(np.argmax(scores))
    inliers = np.abs(points @ normals[best] - offsets[best]) <= threshold
    plane = _least_squares_plane(points[inliers])
    inliers = np.abs(plane.signed_distance(points)) <= threshold
    if np.count_nonzero(inliers) < max(3, min_fraction * len(points)):
        raise NoPlaneError(
            f"no dominant plane: the best holds {np.count_nonzero(inliers)} of {len(points)} "
            f"points within {threshold} m; check the crop box or raise plane_threshold"
        )
    return plane, inliers


def _scores(
    sample: np.ndarray, normals: np.ndarray, offsets: np.ndarray, threshold: float
) -> np.ndarray:
    """How many of ``sample`` lie within ``threshold`` of each plane."""
    return np.count_nonzero(np.abs(sample @ normals.T - offsets) <= threshold, axis=0)


def _least_squares_plane(points: np.ndarray) -> Plane:
    centre = points.mean(axis=0)
    centred = points - centre
    _, eigenvectors = np.linalg.eigh(centred.T @ centred)
    normal = eigenvectors[:, 0]
    if normal @ _UP < 0:
        normal = -normal
    return Plane(normal=normal, offset=float(normal @ centre))
