"""Roll-pitch-yaw conventions of the thesis (annex C): R = Rz(yaw) Ry(pitch) Rx(roll), angles in degrees."""

from __future__ import annotations

import math

import numpy as np


def rpy_deg_to_matrix(rpy_deg) -> np.ndarray:
    """Rotation matrix from (roll, pitch, yaw) [deg], R = Rz(yaw) Ry(pitch) Rx(roll)."""
    r, p, y = np.radians(np.asarray(rpy_deg, dtype=float))
    cr, sr, cp, sp, cy, sy = np.cos(r), np.sin(r), np.cos(p), np.sin(p), np.cos(y), np.sin(y)
    return np.array([
        [cy * cp, cy * sp * sr - sy * cr, cy * sp * cr + sy * sr],
        [sy * cp, sy * sp * sr + cy * cr, sy * sp * cr - cy * sr],
        [-sp, cp * sr, cp * cr],
    ])


def matrix_to_rpy_deg(R) -> np.ndarray:
    """(roll, pitch, yaw) [deg] of a rotation matrix, pitch in [-90, 90] (the inverse of rpy_deg_to_matrix).

    Note that (roll, pitch, yaw) and (roll + 180, 180 - pitch, yaw + 180) give the same matrix; Table 4.1's
    pitch of 135 deg is returned as (180, 45, 180).
    """
    # math.atan2 (the C library's), not numpy's arctan2: numpy dispatches its ufuncs on the CPU's SIMD extensions, and
    # on a CPU with AVX-512 its arctan2 differs from the C library's in the last bit. The suites' Cartesian tasks store
    # these angles and a job's key hashes its task's numbers, so with numpy's arctan2 28 / 31 of the 50 UR5 / Panda
    # Cartesian tasks got new keys on such a machine (twenty-third session). np.hypot is the C library's hypot on
    # both paths (checked with AVX-512 on and off); math.hypot is CPython's own and differed on 2 of the 50 Panda ones.
    R = np.asarray(R, dtype=float)
    r00, r10, r20 = float(R[0, 0]), float(R[1, 0]), float(R[2, 0])
    horizontal = float(np.hypot(r00, r10))
    pitch = math.atan2(-r20, horizontal)
    if horizontal < 1e-12:  # gimbal lock: put all of the rotation in roll
        yaw = 0.0
        roll = math.atan2(float(R[0, 1]) * float(np.sign(-r20)), float(R[1, 1]))
    else:
        yaw = math.atan2(r10, r00)
        roll = math.atan2(float(R[2, 1]), float(R[2, 2]))
    return np.array([math.degrees(roll), math.degrees(pitch), math.degrees(yaw)])


def rotation_angle_rad(R1, R2) -> float:
    """Angle [rad] of the rotation R1^T R2 (0 when the orientations agree)."""
    R = np.asarray(R1).T @ np.asarray(R2)
    s = 0.5 * np.linalg.norm([R[2, 1] - R[1, 2], R[0, 2] - R[2, 0], R[1, 0] - R[0, 1]])
    c = (np.trace(R) - 1.0) / 2.0
    return float(np.arctan2(s, c))  # well conditioned near 0, unlike arccos
