"""The Realman RM65-B arm: its published kinematics, our URDF of it with a parallel gripper, FK and IK.

Numbers are from docs/rm65b.md (Realman's kinematic description and SDK):
six revolute z-axis joints with the origins below, the controller's joint and speed
limits, the link masses. ``forward_kinematics`` is checked against Realman's own
offline SDK (``Robotic_Arm`` ``Algo``) in the tests; the URDF uses the same table, so
the PyBullet arm moves like the real one.
"""
from __future__ import annotations

from dataclasses import dataclass
from pathlib import Path

import numpy as np
from scipy.optimize import least_squares
from scipy.spatial.transform import Rotation


@dataclass(frozen=True)
class JointSpec:
    name: str
    parent: str
    child: str
    xyz: tuple[float, float, float]  # origin in the parent link, m
    rpy: tuple[float, float, float]  # origin rotation, rad (URDF fixed-axis roll-pitch-yaw)
    limit_deg: float  # symmetric controller limit
    max_speed_deg_s: float
    effort_nm: float


HALF_PI = np.pi / 2
JOINTS: tuple[JointSpec, ...] = (
    JointSpec("joint_1", "base_link", "link_1", (0, 0, 0.2405), (0, 0, 0), 178, 180, 60),
    JointSpec("joint_2", "link_1", "link_2", (0, 0, 0), (HALF_PI, -HALF_PI, 0), 130, 180, 60),
    JointSpec("joint_3", "link_2", "link_3", (0.256, 0, 0), (0, 0, HALF_PI), 135, 225, 30),
    JointSpec("joint_4", "link_3", "link_4", (0, -0.21, 0), (HALF_PI, 0, 0), 178, 225, 10),
    JointSpec("joint_5", "link_4", "link_5", (0, 0, 0), (-HALF_PI, 0, 0), 128, 225, 10),
    JointSpec("joint_6", "link_5", "link_6", (0, -0.144, 0), (HALF_PI, 0, 0), 360, 225, 10),
)
LINK_MASS_KG = {"base_link": 1.862, "link_1": 1.51, "link_2": 1.653, "link_3": 0.726, "link_4": 0.671,
                "link_5": 0.647, "link_6": 0.104}
JOINT_LIMITS = np.deg2rad([j.limit_deg for j in JOINTS])  # (6,) rad, symmetric
MAX_SPEED = np.deg2rad([j.max_speed_deg_s for j in JOINTS])  # (6,) rad/s
REACH_M = 0.61

# The gripper on the flange: a palm and two fingers sliding along the flange's y axis.
GRIPPER_PALM_M = 0.06  # palm length along the flange z axis
FINGER_LENGTH_M = 0.09
FINGER_STROKE_M = 0.04  # per finger: the jaw opens to 8 cm
TCP_OFFSET_M = GRIPPER_PALM_M + FINGER_LENGTH_M - 0.015  # flange -> point between the finger pads
GRIPPER_MASS_KG = 0.45


def _transform(xyz, rpy) -> np.ndarray:
    T = np.eye(4)
    T[:3, :3] = Rotation.from_euler("xyz", rpy).as_matrix()
    T[:3, 3] = xyz
    return T


_ORIGINS = [_transform(j.xyz, j.rpy) for j in JOINTS]


def joint_frames(q: np.ndarray) -> list[np.ndarray]:
    """Base-frame transforms of each joint frame after its rotation (6 x (4, 4))."""
    T = np.eye(4)
    frames = []
    for origin, angle in zip(_ORIGINS, q):
        c, s = np.cos(angle), np.sin(angle)
        local = origin.copy()  # origin @ rot_z(angle): only the first two columns turn
        local[:, 0], local[:, 1] = c * origin[:, 0] + s * origin[:, 1], c * origin[:, 1] - s * origin[:, 0]
        T = T @ local
        frames.append(T)
    return frames


def _tcp_and_joint_axes(q: np.ndarray) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray]:
    """TCP position, gripper axis (both (3,)), joint axes and joint origins ((6, 3) each) from one FK pass:
    what the IK's residual and its geometric Jacobian need, without recomputing the frames for each."""
    frames = joint_frames(q)
    axes = np.array([F[:3, 2] for F in frames])
    origins = np.array([F[:3, 3] for F in frames])
    end = frames[-1]
    tcp = end[:3, 3] + TCP_OFFSET_M * end[:3, 2]
    return tcp, end[:3, 2].copy(), axes, origins


def forward_kinematics(q: np.ndarray, tcp: bool = False) -> np.ndarray:
    """(4, 4) base -> flange (or -> tool centre point between the finger pads) for joints ``q`` (rad)."""
    T = joint_frames(np.asarray(q, dtype=np.float64))[-1]
    if tcp:
        T = T @ _transform((0, 0, TCP_OFFSET_M), (0, 0, 0))
    return T


def pose_to_sdk(T: np.ndarray) -> list[float]:
    """[x, y, z (m), rx, ry, rz (rad)] as Realman's SDK reports poses (scipy extrinsic 'xyz')."""
    return [*T[:3, 3].tolist(), *Rotation.from_matrix(T[:3, :3]).as_euler("xyz").tolist()]


class UnreachableError(ValueError):
    """No joint configuration within the limits reaches the asked pose."""


@dataclass
class IKSolution:
    q: np.ndarray  # (6,) rad, within the limits
    position_error_m: float
    orientation_error_deg: float


_ORIENTATION_WEIGHT = 0.1  # m per rad: 1 degree of tilt costs as much as 1.7 mm of position


def posture_seeds(point: np.ndarray) -> list[np.ndarray]:
    """Starts covering the arm's postures (facing or turned away, elbow up or down, wrist flipped)."""
    facing = float(np.arctan2(point[1], point[0]))
    seeds = []
    for q1 in (facing, facing - np.pi if facing > 0 else facing + np.pi):
        for q2, q3 in ((-0.8, -0.9), (-0.8, 0.9), (0.8, 0.9), (0.8, -0.9)):
            for q5 in (-1.4, 1.4):
                seeds.append(np.array([q1, q2, q3, 0.0, q5, 0.0]))
    return seeds


def solve_pointing(point: np.ndarray, direction: np.ndarray, q_seed: np.ndarray, tolerance_m: float = 0.002,
                   tolerance_deg: float = 1.0) -> IKSolution:
    """Joints that put the TCP at ``point`` (base frame) with the gripper axis along ``direction``.

    The rotation about the gripper's own axis is left free: joint 6 turns the gripper
    about it, so only five joints are solved for and joint 6 keeps its seed value. Among
    the postures that converge, the one nearest the seed wins.
    """
    point = np.asarray(point, dtype=np.float64)
    q_seed = np.asarray(q_seed, dtype=np.float64)
    down = np.asarray(direction, dtype=np.float64)
    down = down / np.linalg.norm(down)
    if np.linalg.norm(point - np.array([0, 0, JOINTS[0].xyz[2]])) > REACH_M + TCP_OFFSET_M:
        raise UnreachableError(f"target {np.round(point, 3).tolist()} m is beyond the arm's reach "
                               f"({REACH_M + TCP_OFFSET_M:.2f} m from the shoulder with the gripper)")
    q6 = float(np.clip(q_seed[5], -JOINT_LIMITS[5], JOINT_LIMITS[5]))

    cache: dict[bytes, tuple] = {}  # least_squares asks for the Jacobian where it has just evaluated

    def kinematics(q5: np.ndarray) -> tuple:
        key = q5.tobytes()
        if key not in cache:
            cache.clear()
            cache[key] = _tcp_and_joint_axes(np.append(q5, q6))
        return cache[key]

    def residual(q5: np.ndarray) -> np.ndarray:
        tcp, z, _, _ = kinematics(q5)
        return np.concatenate([point - tcp, _ORIENTATION_WEIGHT * np.cross(z, down)])

    def jac(q5: np.ndarray) -> np.ndarray:
        tcp, z, axes, origins = kinematics(q5)
        w = axes[:5]
        linear = np.cross(w, tcp - origins[:5])  # (5, 3): each joint's contribution to the TCP velocity
        # d(z x down)/dq = (w x z) x down for each joint's angular velocity w.
        dz = np.cross(np.cross(w, z), down)
        return np.vstack([-linear.T, _ORIENTATION_WEIGHT * dz.T])

    lo, hi = -JOINT_LIMITS[:5], JOINT_LIMITS[:5]
    best: IKSolution | None = None
    for start in [q_seed] + posture_seeds(point):
        x0 = np.clip(start[:5], lo + 1e-6, hi - 1e-6)
        q5 = least_squares(residual, x0, jac=jac, bounds=(lo, hi), xtol=1e-10, ftol=1e-12, gtol=1e-12,
                           max_nfev=60).x
        q = np.append(q5, q6)
        T = forward_kinematics(q, tcp=True)
        pos = float(np.linalg.norm(point - T[:3, 3]))
        ang = float(np.rad2deg(np.arccos(np.clip(T[:3, 2] @ down, -1.0, 1.0))))
        if pos <= tolerance_m and ang <= tolerance_deg:
            if best is None or np.abs(q - q_seed).sum() < np.abs(best.q - q_seed).sum():
                best = IKSolution(q, pos, ang)
            if start is q_seed:
                break  # converged from where the arm is: the smallest motion there is
    if best is None:
        raise UnreachableError(f"no grasp along {np.round(down, 2).tolist()} within the joint limits reaches "
                               f"{np.round(point, 3).tolist()} m in the arm's base frame")
    return best


def solve_top_down(point: np.ndarray, q_seed: np.ndarray) -> IKSolution:
    """Joints for the gripper pointing straight down at ``point`` (base frame)."""
    try:
        return solve_pointing(point, np.array([0.0, 0.0, -1.0]), q_seed)
    except UnreachableError as exc:
        raise UnreachableError(str(exc).replace("no grasp along [0.0, 0.0, -1.0]", "no top-down grasp")) from None


GRASP_TILTS_DEG = (0.0, 20.0, -20.0, 35.0, -35.0, 50.0)  # top-down first; leaning out (+) or in (-) when it cannot reach


def grasp_direction(point: np.ndarray, tilt_deg: float) -> np.ndarray:
    """Gripper axis pointing down, leaning away from the base by ``tilt_deg`` (negative: towards it)."""
    radial = np.array([point[0], point[1], 0.0])
    n = np.linalg.norm(radial)
    radial = radial / n if n > 1e-9 else np.array([1.0, 0.0, 0.0])
    t = np.deg2rad(tilt_deg)
    return np.cos(t) * np.array([0.0, 0.0, -1.0]) + np.sin(t) * radial


def solve_grasp(point: np.ndarray, q_seed: np.ndarray,
                tilts: tuple[float, ...] = GRASP_TILTS_DEG) -> tuple[IKSolution, np.ndarray]:
    """The first of ``tilts`` (degrees from top-down, + leaning away from the base) that reaches ``point``;
    returns the joints and the gripper axis."""
    reasons = []
    for tilt in tilts:
        d = grasp_direction(point, tilt)
        try:
            return solve_pointing(point, d, q_seed), d
        except UnreachableError as exc:
            reasons.append(str(exc))
            if "beyond the arm's reach" in str(exc):
                break
    raise UnreachableError(f"no grasp within {max(abs(t) for t in tilts):.0f} degrees of top-down reaches "
                           f"{np.round(point, 3).tolist()} m: {reasons[-1]}")


# --- URDF -----------------------------------------------------------------------------------------
# Link geometry is simple shapes (cylinders along each link, boxes for the gripper) with the
# published masses; inertias are those of the shapes.
_LINK_SHAPES = {  # name: (radius, length, xyz of the cylinder centre, rpy of its axis)
    "base_link": (0.05, 0.2405, (0, 0, 0.12), (0, 0, 0)),
    "link_1": (0.045, 0.09, (0, 0, 0), (0, 0, 0)),
    "link_2": (0.04, 0.256, (0.128, 0, 0), (0, HALF_PI, 0)),
    "link_3": (0.035, 0.09, (0, 0, 0), (0, 0, 0)),
    "link_4": (0.032, 0.21, (0, 0, -0.105), (0, 0, 0)),
    "link_5": (0.03, 0.144, (0, -0.072, 0), (HALF_PI, 0, 0)),
    "link_6": (0.032, 0.02, (0, 0, -0.01), (0, 0, 0)),
}


def _cylinder_inertia(mass: float, r: float, h: float) -> str:
    ixx = mass * (3 * r * r + h * h) / 12
    izz = mass * r * r / 2
    return f'<inertia ixx="{ixx:.6g}" iyy="{ixx:.6g}" izz="{izz:.6g}" ixy="0" ixz="0" iyz="0"/>'


def _box_inertia(mass: float, size: tuple[float, float, float]) -> str:
    x, y, z = size
    return (f'<inertia ixx="{mass * (y * y + z * z) / 12:.6g}" iyy="{mass * (x * x + z * z) / 12:.6g}" '
            f'izz="{mass * (x * x + y * y) / 12:.6g}" ixy="0" ixz="0" iyz="0"/>')


def _link(name: str, mass: float, inertia: str, geometry: str, xyz, rpy, colour: str) -> str:
    o = f'<origin xyz="{" ".join(f"{v:.6g}" for v in xyz)}" rpy="{" ".join(f"{v:.6g}" for v in rpy)}"/>'
    return (f'  <link name="{name}">\n    <inertial>{o}<mass value="{mass}"/>{inertia}</inertial>\n'
            f'    <visual>{o}<geometry>{geometry}</geometry><material name="{colour}"/></visual>\n'
            f'    <collision>{o}<geometry>{geometry}</geometry></collision>\n  </link>\n')


def urdf_text() -> str:
    """The RM65-B with the parallel gripper as URDF text, from the tables above."""
    out = ['<?xml version="1.0"?>\n<robot name="rm65b_gripper">\n',
           '  <material name="white"><color rgba="0.9 0.9 0.92 1"/></material>\n',
           '  <material name="dark"><color rgba="0.2 0.2 0.22 1"/></material>\n']
    for name, (r, h, xyz, rpy) in _LINK_SHAPES.items():
        out.append(_link(name, LINK_MASS_KG[name], _cylinder_inertia(LINK_MASS_KG[name], r, h),
                         f'<cylinder radius="{r}" length="{h}"/>', xyz, rpy, "white"))
    for j in JOINTS:
        lim = np.deg2rad(j.limit_deg)
        out.append(f'  <joint name="{j.name}" type="revolute"><parent link="{j.parent}"/><child link="{j.child}"/>'
                   f'<origin xyz="{" ".join(map(str, j.xyz))}" rpy="{" ".join(f"{v:.10g}" for v in j.rpy)}"/>'
                   f'<axis xyz="0 0 1"/><limit lower="{-lim:.6f}" upper="{lim:.6f}" effort="{j.effort_nm}" '
                   f'velocity="{np.deg2rad(j.max_speed_deg_s):.6f}"/></joint>\n')
    palm = (0.04, 0.1, GRIPPER_PALM_M)
    out.append(_link("gripper_palm", 0.3, _box_inertia(0.3, palm), f'<box size="{" ".join(map(str, palm))}"/>',
                     (0, 0, GRIPPER_PALM_M / 2), (0, 0, 0), "dark"))
    out.append('  <joint name="gripper_mount" type="fixed"><parent link="link_6"/><child link="gripper_palm"/>'
               '<origin xyz="0 0 0" rpy="0 0 0"/></joint>\n')
    finger = (0.02, 0.012, FINGER_LENGTH_M)
    for side, sign in (("left", 1), ("right", -1)):
        # Joint value 0 = closed (pads meet at the jaw's centre plane); FINGER_STROKE_M = open.
        out.append(_link(f"finger_{side}", 0.075, _box_inertia(0.075, finger),
                         f'<box size="{" ".join(map(str, finger))}"/>',
                         (0, sign * finger[1] / 2, FINGER_LENGTH_M / 2), (0, 0, 0), "dark"))
        out.append(f'  <joint name="finger_{side}_joint" type="prismatic"><parent link="gripper_palm"/>'
                   f'<child link="finger_{side}"/><origin xyz="0 0 {GRIPPER_PALM_M}" rpy="0 0 0"/>'
                   f'<axis xyz="0 {sign} 0"/><limit lower="0" upper="{FINGER_STROKE_M}" effort="40" velocity="0.1"/>'
                   '</joint>\n')
    out.append('  <link name="tcp"><inertial><mass value="0.001"/>'
               '<inertia ixx="1e-7" iyy="1e-7" izz="1e-7" ixy="0" ixz="0" iyz="0"/></inertial></link>\n'
               '  <joint name="tcp_joint" type="fixed"><parent link="link_6"/>'
               f'<child link="tcp"/><origin xyz="0 0 {TCP_OFFSET_M}" rpy="0 0 0"/></joint>\n</robot>\n')
    return "".join(out)


def write_urdf(path: Path) -> Path:
    path = Path(path)
    path.write_text(urdf_text())
    return path
