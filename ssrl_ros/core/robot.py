"""The PUMA 560 arm: standard-DH forward kinematics and its joint space (SPEC §3).

Parameters come from `config/puma560.yaml`. Everything here is vectorised over poses.
"""

from __future__ import annotations

import functools
from dataclasses import dataclass

import numpy as np

from ..config import load_yaml
from ..errors import ConfigError


@dataclass(frozen=True)
class Robot:
    """A serial arm in standard DH form; angles in radians, lengths in metres."""

    name: str
    base_frame: str
    joint_names: tuple[str, ...]
    a: np.ndarray
    d: np.ndarray
    alpha: np.ndarray
    lower: np.ndarray  # joint limits (rad)
    upper: np.ndarray

    @property
    def dof(self) -> int:
        return len(self.joint_names)

    def forward_kinematics(self, q: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """Position (N, 3) and rotation matrix (N, 3, 3) of the last frame for joints q (N, dof).

        Link transform: Rz(theta) Tz(d) Tx(a) Rx(alpha).
        """
        q = np.atleast_2d(np.asarray(q, dtype=np.float64))
        if q.shape[1] != self.dof:
            raise ValueError(f"expected {self.dof} joint values per pose, got {q.shape[1]}")
        n = q.shape[0]
        rot = np.broadcast_to(np.eye(3), (n, 3, 3)).copy()
        pos = np.zeros((n, 3))
        for i in range(self.dof):
            ct, st = np.cos(q[:, i]), np.sin(q[:, i])
            ca, sa = np.cos(self.alpha[i]), np.sin(self.alpha[i])
            link = np.empty((n, 3, 3))
            link[:, 0, 0], link[:, 0, 1], link[:, 0, 2] = ct, -st * ca, st * sa
            link[:, 1, 0], link[:, 1, 1], link[:, 1, 2] = st, ct * ca, -ct * sa
            link[:, 2, 0], link[:, 2, 1], link[:, 2, 2] = 0.0, sa, ca
            offset = np.stack([self.a[i] * ct, self.a[i] * st, np.full(n, self.d[i])], axis=1)
            pos = pos + np.einsum("nij,nj->ni", rot, offset)
            rot = np.einsum("nij,njk->nik", rot, link)
        return pos, rot


def rotation_to_quaternion(rot: np.ndarray) -> np.ndarray:
    """Unit quaternions (N, 4) as (x, y, z, w) with w >= 0, from rotation matrices (N, 3, 3)."""
    rot = np.asarray(rot, dtype=np.float64).reshape(-1, 3, 3)
    m = rot
    tr = m[:, 0, 0] + m[:, 1, 1] + m[:, 2, 2]
    # Shepperd: pick the largest of 4w^2, 4x^2, 4y^2, 4z^2 for numerical stability.
    cand = np.stack(
        [1 + tr, 1 + 2 * m[:, 0, 0] - tr, 1 + 2 * m[:, 1, 1] - tr, 1 + 2 * m[:, 2, 2] - tr], axis=1
    )
    best = np.argmax(cand, axis=1)
    quat = np.empty((rot.shape[0], 4))
    for case in range(4):
        sel = best == case
        if not np.any(sel):
            continue
        r = m[sel]
        s = 2.0 * np.sqrt(np.maximum(cand[sel, case], 0.0))
        if case == 0:
            w = s / 4
            x = (r[:, 2, 1] - r[:, 1, 2]) / s
            y = (r[:, 0, 2] - r[:, 2, 0]) / s
            z = (r[:, 1, 0] - r[:, 0, 1]) / s
        elif case == 1:
            x = s / 4
            w = (r[:, 2, 1] - r[:, 1, 2]) / s
            y = (r[:, 0, 1] + r[:, 1, 0]) / s
            z = (r[:, 0, 2] + r[:, 2, 0]) / s
        elif case == 2:
            y = s / 4
            w = (r[:, 0, 2] - r[:, 2, 0]) / s
            x = (r[:, 0, 1] + r[:, 1, 0]) / s
            z = (r[:, 1, 2] + r[:, 2, 1]) / s
        else:
            z = s / 4
            w = (r[:, 1, 0] - r[:, 0, 1]) / s
            x = (r[:, 0, 2] + r[:, 2, 0]) / s
            y = (r[:, 1, 2] + r[:, 2, 1]) / s
        quat[sel] = np.stack([x, y, z, w], axis=1)
    quat *= np.where(quat[:, 3:4] < 0, -1.0, 1.0)
    return quat / np.linalg.norm(quat, axis=1, keepdims=True)


@functools.lru_cache(maxsize=None)
def puma560() -> Robot:
    """The PUMA 560 of `config/puma560.yaml`."""
    cfg = load_yaml("puma560.yaml")
    try:
        joints = cfg["joints"]
        robot = Robot(
            name=str(cfg.get("robot", "puma560")),
            base_frame=str(cfg.get("base_frame", "base_link")),
            joint_names=tuple(str(j["name"]) for j in joints),
            a=np.array([float(j["a"]) for j in joints]),
            d=np.array([float(j["d"]) for j in joints]),
            alpha=np.array([float(j["alpha_pi"]) * np.pi for j in joints]),
            lower=np.deg2rad([float(j["limits_deg"][0]) for j in joints]),
            upper=np.deg2rad([float(j["limits_deg"][1]) for j in joints]),
        )
    except (KeyError, TypeError, IndexError, ValueError) as exc:
        raise ConfigError(f"puma560.yaml: malformed joint table ({exc!r})") from exc
    if robot.dof != 6 or np.any(robot.upper <= robot.lower):
        raise ConfigError("puma560.yaml: expected 6 joints with lower < upper limits")
    for arr in (robot.a, robot.d, robot.alpha, robot.lower, robot.upper):
        arr.setflags(write=False)
    return robot
