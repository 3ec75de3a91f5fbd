"""Shape estimate of the object points: centroids, height, principal axes, posture."""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from graspgen.plane import Plane


@dataclass(frozen=True)
class ObjectEstimate:
    """What the planners know of an unknown object from its visible points.

    Attributes:
        plane: the supporting plane (normal up).
        mean: plain mean of the visible points (the baseline's centroid).
        corrected: mean moved along the normal to half the object's height above the plane.
        height: object top above the plane (a high percentile of the point heights).
        axes: (3, 3) principal axes u1, u2, u3 as columns, by decreasing eigenvalue.
        eigenvalues: λ1 ≥ λ2 ≥ λ3.
        horizontal_axes: (3, 2) major and minor axes of the points projected onto the plane.
        horizontal_eigenvalues: their eigenvalues, major first.
        horizontal_extent: extent of the points along each horizontal axis.
        principal_tilt_deg: angle between u1 and the plane normal, in [0, 90].
    """

    plane: Plane
    mean: np.ndarray
    corrected: np.ndarray
    height: float
    axes: np.ndarray
    eigenvalues: np.ndarray
    horizontal_axes: np.ndarray
    horizontal_eigenvalues: np.ndarray
    horizontal_extent: np.ndarray
    principal_tilt_deg: float

    def is_upright(self, upright_angle_deg: float, upright_ratio: float) -> bool:
        """Upright when u1 is near vertical or the object stands taller than it is long."""
        return bool(
            self.principal_tilt_deg < upright_angle_deg
            or self.height > upright_ratio * self.horizontal_extent[0]
        )

    def is_round(self, round_ratio: float) -> bool:
        """True when the horizontal cross-section has no clear major axis."""
        major, minor = self.horizontal_eigenvalues
        return bool(major <= 0 or minor / major > round_ratio)


def estimate(points: np.ndarray, plane: Plane, top_percentile: float = 99.0) -> ObjectEstimate:
    """Computes the shape estimate of an object's (N >= 3, 3) points resting on ``plane``."""
    normal = plane.normal
    heights = plane.signed_distance(points)
    height = float(np.percentile(heights, top_percentile))
    mean = points.mean(axis=0)
    corrected = mean - (plane.signed_distance(mean[None])[0] - 0.5 * height) * normal

    centred = points - mean
    eigenvalues, eigenvectors = np.linalg.eigh(centred.T @ centred / len(points))
    order = np.argsort(eigenvalues)[::-1]
    axes, eigenvalues = eigenvectors[:, order], np.clip(eigenvalues[order], 0.0, None)
    tilt = float(np.degrees(np.arccos(np.clip(abs(axes[:, 0] @ normal), 0.0, 1.0))))

    basis = _plane_basis(normal)
    flat = centred @ basis
    h_values, h_vectors = np.linalg.eigh(flat.T @ flat / len(points))
    h_order = np.argsort(h_values)[::-1]
    horizontal_axes = basis @ h_vectors[:, h_order]
    projections = centred @ horizontal_axes
    return ObjectEstimate(
        plane=plane,
        mean=mean,
        corrected=corrected,
        height=height,
        axes=axes,
        eigenvalues=eigenvalues,
        horizontal_axes=horizontal_axes,
        horizontal_eigenvalues=np.clip(h_values[h_order], 0.0, None),
        horizontal_extent=robust_extent(projections),
        principal_tilt_deg=tilt,
    )


def robust_extent(projections: np.ndarray) -> np.ndarray:
    """Extent of 1-D projections (or of each column) between the 1st and 99th percentiles.

    Depth noise lifts stray table points above the plane threshold; trimming the tails keeps them
    from widening the object.
    """
    low, high = np.percentile(projections, [1.0, 99.0], axis=0)
    return high - low


def _plane_basis(normal: np.ndarray) -> np.ndarray:
    """(3, 2) orthonormal basis of the plane, first column as close to world x as possible."""
    seed = np.array([1.0, 0.0, 0.0]) if abs(normal[0]) < 0.9 else np.array([0.0, 1.0, 0.0])
    first = seed - (seed @ normal) * normal
    first /= np.linalg.norm(first)
    return np.stack([first, np.cross(normal, first)], axis=1)
