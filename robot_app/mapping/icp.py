"""Point-to-line ICP: the last refinement of a correlative match. The likelihood field is
built on grid cells and so cannot place a scan closer than a fraction of a cell; the
reference points themselves, with line normals from their neighbours, can."""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
from scipy.spatial import cKDTree

from drivers.interfaces import Pose2D, wrap_angle


class LineReference:
    """Reference points (N, 2) in the world (m) with the normal of the line through each
    point's ``k`` nearest neighbours (the minor axis of their scatter). Neighbours in
    space, not in beam order: points of several scans of the same wall average out."""

    def __init__(self, points: np.ndarray, k: int = 6) -> None:
        self.points = np.asarray(points, float)
        self.tree = cKDTree(self.points)
        k = min(k, len(self.points))
        _, idx = self.tree.query(self.points, k=k)
        nb = self.points[idx.reshape(len(self.points), k)]
        nb = nb - nb.mean(axis=1, keepdims=True)
        a = np.einsum("nk,nk->n", nb[..., 0], nb[..., 0])
        b = np.einsum("nk,nk->n", nb[..., 0], nb[..., 1])
        c = np.einsum("nk,nk->n", nb[..., 1], nb[..., 1])
        phi = 0.5 * np.arctan2(2 * b, a - c)            # the line's direction
        self.normals = np.stack([-np.sin(phi), np.cos(phi)], axis=1)


@dataclass(frozen=True)
class IcpResult:
    pose: Pose2D
    inliers: float             # fraction of the scan's points with a correspondence
    rms_m: float               # point-to-line residual of the inliers


def refine(ref: LineReference, pts: np.ndarray, pose: Pose2D, max_dist_m: float = 0.1,
           iterations: int = 8, damping: float = 1e-4) -> IcpResult:
    """Gauss-Newton on the point-to-line distances of robot-frame ``pts`` placed at
    ``pose`` (world, m / rad). Damping keeps directions the lines do not constrain (along a
    corridor) where they started."""
    x, y, th = pose.x, pose.y, pose.theta
    inl = np.zeros(len(pts), bool)
    r = np.zeros(0)
    for _ in range(iterations):
        c, s = math.cos(th), math.sin(th)
        q = pts @ np.array([[c, s], [-s, c]]) + (x, y)
        d, idx = ref.tree.query(q, distance_upper_bound=max_dist_m)
        inl = np.isfinite(d)
        if inl.sum() < 10:
            break
        n = ref.normals[idx[inl]]
        qi = q[inl]
        r = np.einsum("ij,ij->i", n, qi - ref.points[idx[inl]])
        rot = qi - (x, y)                                     # R p
        J = np.stack([n[:, 0], n[:, 1], n[:, 1] * rot[:, 0] - n[:, 0] * rot[:, 1]], axis=1)
        H = J.T @ J + damping * len(r) * np.eye(3)
        step = -np.linalg.solve(H, J.T @ r)
        x, y, th = x + step[0], y + step[1], th + step[2]
        if abs(step[0]) + abs(step[1]) < 1e-4 and abs(step[2]) < 1e-4:
            break
    rms = float(np.sqrt(np.mean(r ** 2))) if len(r) else math.inf
    return IcpResult(Pose2D(x, y, wrap_angle(th)), float(inl.mean()) if len(pts) else 0.0, rms)
