"""A view's per-pixel work as compiled loops (numba): the incidence cosines, the Kinect noise's
pass over every pixel, and the back-projection.

Each is one pass over the image with no whole-image temporaries, where the NumPy it replaces
made ten to twenty: on the GPU hosts' cores (16-core Xeons in VMs) those temporaries made a
noisy view's NumPy four times this 2-core VM's, and the render stage most of a run's host work.
The arithmetic is NumPy's, operation for operation in the same precision (float32 for the
noise, float64 for the points, no fused multiply-adds): the noise is the same to the last bit,
the points to their float32 rounding (the rotation's sums in BLAS's order or in this one); the
random draws stay NumPy's, made before a loop reads them.
"""

from __future__ import annotations

import math

import numba
import numpy as np

_ZERO, _ONE = np.float32(0.0), np.float32(1.0)
# cached beside this file (compiled once a machine); a division by zero gives NumPy's inf or NaN,
# not Python's ZeroDivisionError
_compiled = numba.njit(cache=True, error_model="numpy")


@_compiled
def _slope_to_nearer(before, here, after, has_before, has_after):
    """dz / z' to the neighbour nearer in depth (forward on a tie, z' the neighbour's depth);
    a pixel on the image's border takes the one neighbour it has."""
    if not has_before:
        return (after - here) / after
    backward = (here - before) / before
    if not has_after:
        return backward
    ahead, behind = abs(after - here), abs(here - before)
    if ahead <= behind or math.isnan(behind):
        return (after - here) / after
    return backward


@_compiled
def incidence_cosines_into(depth, ray_x, ray_y, fx, fy, out):
    """Fills ``out`` (H, W) with each pixel's incidence cosine (``noise.incidence_cosines``)
    from ``depth`` (H, W), the rays' ``ray_x`` (W) and ``ray_y`` (H) and ``fx``, ``fy``, all
    in the depth's precision; 0 where no normal is found, at most 1."""
    height, width = depth.shape
    zero, one = depth.dtype.type(0.0), depth.dtype.type(1.0)
    for i in range(height):
        ry = ray_y[i]
        for j in range(width):
            here = depth[i, j]
            left = depth[i, j - 1] if j > 0 else here
            right = depth[i, j + 1] if j < width - 1 else here
            up = depth[i - 1, j] if i > 0 else here
            down = depth[i + 1, j] if i < height - 1 else here
            gx = fx * _slope_to_nearer(left, here, right, j > 0, j < width - 1)
            gy = fy * _slope_to_nearer(up, here, down, i > 0, i < height - 1)
            rx = ray_x[j]
            tilt = one + gx * rx + gy * ry
            cosine = one / np.sqrt((gx * gx + gy * gy + tilt * tilt) * (one + rx * rx + ry * ry))
            if math.isnan(cosine) or cosine < zero:
                cosine = zero
            out[i, j] = min(cosine, one)


@_compiled
def kinect_pixels(
    clean, theta, cosine, draws, offsets, normals, reflectivity, model, out, edges, losses
):
    """The Kinect noise of every pixel up to the draws whose number depends on the image.

    Fills ``out`` with each pixel's depth read at its lateral offset (``draws`` (2, H, W)
    indices into ``offsets``), plus ``normals`` times the axial sigma, in ``model``'s depth
    steps; and lists, in pixel order, each edge pixel (index, the depth across its largest step
    over the jump, its value before the steps) in ``edges`` (3, N) and each pixel that may
    drop out (index, its chance) in ``losses`` (2, N). ``model``: the axial coefficients a, b,
    c, d (mm), the capped angle, pi / 2, 1e-3, the edge jump, the grazing ramp's start and
    width, the least amplitude, the depth step, the least depth. Returns the numbers listed.
    """
    height, width = clean.shape
    a, b, c, d = model[0], model[1], model[2], model[3]
    cap, right_angle, milli, jump, start = model[4], model[5], model[6], model[7], model[8]
    ramp, least_amplitude, step, least_depth = model[9], model[10], model[11], model[12]
    listed_edges = listed_losses = 0
    for i in range(height):
        for j in range(width):
            row = min(max(i + offsets[draws[0, i, j]], 0), height - 1)
            col = min(max(j + offsets[draws[1, i, j]], 0), width - 1)
            z = clean[row, col]
            angle = theta[i, j]
            capped = min(angle, cap)
            steep = right_angle - capped
            grazing = d * (z * np.sqrt(z)) * (capped * capped) / (steep * steep)
            sigma = (a + b * z + c * (z * z) + grazing) * milli
            value = z + normals[i, j] * sigma
            here = clean[i, j]
            largest, far = _ZERO, _ZERO
            for neighbour in (
                clean[i - 1, j] if i > 0 else here,
                clean[i + 1, j] if i < height - 1 else here,
                clean[i, j - 1] if j > 0 else here,
                clean[i, j + 1] if j < width - 1 else here,
            ):
                size = abs(neighbour - here)
                if size > largest:  # False where NaN
                    largest, far = size, neighbour
            pixel = i * width + j
            if largest > jump:
                edges[0, listed_edges], edges[1, listed_edges] = pixel, far
                edges[2, listed_edges] = value
                listed_edges += 1
            ramped = min(max((angle - start) / ramp, _ZERO), _ONE)
            nearest = max(here, least_depth)
            amplitude = reflectivity[i, j] * cosine[i, j] / (nearest * nearest)
            weak = min(max(_ONE - amplitude / least_amplitude, _ZERO), _ONE)
            chance = max(ramped, weak)
            if chance > 0 and not math.isnan(here):  # NumPy's NaN amplitude: no chance
                losses[0, listed_losses], losses[1, listed_losses] = pixel, chance
                listed_losses += 1
            if step > 0:
                value = np.rint(value / step) * step
            out[i, j] = value
    return listed_edges, listed_losses


@_compiled
def back_project_into(depth, cx, cy, fx, fy, pose, out):
    """Fills ``out``'s first rows with the world points (float32) of ``depth``'s pixels that
    have a depth (finite, positive), in row-major order, through the 4x4 ``pose``, computed in
    float64 as ``graspgen.cloud.depth_to_points``; returns their number."""
    height, width = depth.shape
    count = 0
    for i in range(height):
        for j in range(width):
            z = np.float64(depth[i, j])
            if not (z > 0) or math.isinf(z):
                continue
            x = (j - cx) * z / fx
            y = (i - cy) * z / fy
            for axis in range(3):
                point = x * pose[axis, 0] + y * pose[axis, 1] + z * pose[axis, 2]
                out[count, axis] = point + pose[axis, 3]
            count += 1
    return count
