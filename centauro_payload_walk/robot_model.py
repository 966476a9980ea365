"""CENTAURO's nominal model: the one source of truth for joint order, frames and the standing pose.

Loaded from example-robot-data's URDF and SRDF; the simulator (sim_bridge.mujoco_model) builds MuJoCo from the
same URDF.
The controllers use this nominal model: it never contains the payload.

Joint order (`JOINT_NAMES`, 39 actuated joints) is pinocchio's, i.e. the order of the velocity vector
after the 6 free-flyer dofs: 4 legs x [hip_yaw, hip_pitch, knee_pitch, ankle_pitch, ankle_yaw, j_wheel]
(legs 1 = LF, 2 = RF, 3 = LH, 4 = RH), torso_yaw, left arm j_arm1_1..6, right arm j_arm2_1..6,
d435_head_joint, velodyne_joint. Configuration layout: q = [pelvis xyz, pelvis quat xyzw, joints] (46),
velocity v = [pelvis linear, pelvis angular (local frame), joint rates] (45).
"""

from __future__ import annotations

from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path

import numpy as np
import pinocchio as pin

from centauro_payload_walk.errors import ModelError

LEG_KEYS = ("lf", "rf", "lh", "rh")
FRONT_LEGS = ("lf", "rf")
LEG_INDEX = {"lf": 1, "rf": 2, "lh": 3, "rh": 4}  # URDF suffixes
CONTACT_FRAMES = {leg: f"contact_{i}" for leg, i in LEG_INDEX.items()}
WHEEL_JOINTS = tuple(f"j_wheel_{i}" for i in (1, 2, 3, 4))
HAND_FRAMES = {"left": "ball1", "right": "ball2"}  # payload attachment points (hand centres)
IMU_FRAME = "imu_link"
BASE_FRAME = "pelvis"
LEFT_ARM_JOINTS = tuple(f"j_arm1_{i}" for i in range(1, 7))
RIGHT_ARM_JOINTS = tuple(f"j_arm2_{i}" for i in range(1, 7))
ARM_JOINTS = LEFT_ARM_JOINTS + RIGHT_ARM_JOINTS
UPPER_BODY_JOINTS = ("torso_yaw", *ARM_JOINTS, "d435_head_joint", "velodyne_joint")
WHEEL_RADIUS_M = 0.124
GRAVITY_MPS2 = 9.81
_MESH_PACKAGE_URI = "package://example-robot-data/"  # how the URDF names its meshes
# Standing stance: contact points in the pelvis frame (x, y), on the ground plane z = 0. Symmetric version
# of example-robot-data's q0, whose left-front leg is tilted and 7 mm off the ground.
STANDING_FOOT_XY_M = {"lf": (0.47, 0.355), "rf": (0.47, -0.355), "lh": (-0.217, 0.355), "rh": (-0.217, -0.355)}


# PD gain groups of the joints' position servos (config/shared.yaml: kp_<group>, kd_<group>; the simulator applies
# them, the controller reconstructs a held setpoint from them)
JOINT_GROUPS = ("leg", "ankle", "wheel", "torso", "arm", "wrist", "head")
JOINT_GAIN_RANGE = (0.01, 20000.0)  # of every kp_<group> [N m/rad] and kd_<group> [N m s/rad]
SERVO_GAIN_PARAMETERS = tuple(f"{kind}_{group}" for group in JOINT_GROUPS for kind in ("kp", "kd"))


def joint_group(name: str) -> str:
    """PD gain group of a joint."""
    if name.startswith(("hip_", "knee_")):
        return "leg"
    if name.startswith("ankle_"):
        return "ankle"
    if name.startswith("j_wheel"):
        return "wheel"
    if name == "torso_yaw":
        return "torso"
    if name.startswith("j_arm"):
        return "wrist" if name[-1] in "56" else "arm"
    return "head"


def leg_joints(leg: str) -> tuple[str, ...]:
    i = LEG_INDEX[leg]
    return (f"hip_yaw_{i}", f"hip_pitch_{i}", f"knee_pitch_{i}", f"ankle_pitch_{i}", f"ankle_yaw_{i}", f"j_wheel_{i}")


@dataclass(frozen=True)
class RobotModel:
    """Nominal pinocchio model of CENTAURO with its names and standing pose (feet on z = 0)."""

    urdf_path: Path
    model: pin.Model = field(repr=False)
    joint_names: tuple[str, ...]
    q_standing: np.ndarray = field(repr=False)  # (46,) pelvis above the ground so the contact points are at z = 0
    mesh_dir: Path

    @property
    def nq(self) -> int:
        return int(self.model.nq)

    @property
    def nv(self) -> int:
        return int(self.model.nv)

    @property
    def n_joints(self) -> int:
        return len(self.joint_names)

    def joint_index(self, name: str) -> int:
        """Index of an actuated joint in JOINT_NAMES order (= q[7 + i], v[6 + i])."""
        try:
            return self.joint_names.index(name)
        except ValueError:
            raise ModelError(f"unknown joint '{name}'") from None

    def frame_id(self, name: str) -> int:
        if not self.model.existFrame(name):
            raise ModelError(f"frame '{name}' is not in the CENTAURO model")
        return int(self.model.getFrameId(name))

    @property
    def joint_lower_rad(self) -> np.ndarray:  # (39,)
        return np.asarray(self.model.lowerPositionLimit[7:], dtype=float)

    @property
    def joint_upper_rad(self) -> np.ndarray:  # (39,)
        return np.asarray(self.model.upperPositionLimit[7:], dtype=float)

    @property
    def joint_velocity_limit(self) -> np.ndarray:  # (39,) rad/s
        return np.asarray(self.model.velocityLimit[6:], dtype=float)

    @property
    def joint_effort_limit(self) -> np.ndarray:  # (39,) N m
        return np.asarray(self.model.effortLimit[6:], dtype=float)

    @property
    def has_position_limits(self) -> np.ndarray:  # (39,) wheels are continuous (URDF gives 0..0)
        return self.joint_upper_rad > self.joint_lower_rad

    @property
    def total_mass_kg(self) -> float:
        return float(pin.computeTotalMass(self.model))

    def urdf_text(self, mesh_root: str) -> str:
        """The URDF with its `package://example-robot-data/` mesh references rooted at `mesh_root` instead.

        MuJoCo takes a directory, RViz and Foxglove a URI (`file://` + directory: no ROS package to resolve).
        """
        text = self.urdf_path.read_text(encoding="utf-8")
        return text.replace(_MESH_PACKAGE_URI, f"{mesh_root.rstrip('/')}/")

    def robot_description(self) -> str:
        """/robot_description: the URDF the simulator is built from, meshes as file:// URIs on this machine."""
        return self.urdf_text(self.mesh_dir.as_uri())

    def q_from_joints(self, world_T_pelvis: pin.SE3, joint_positions: np.ndarray) -> np.ndarray:
        """Assemble a full configuration (46,) from a base pose and the 39 joint angles."""
        q = np.empty(self.nq)
        q[:7] = pin.SE3ToXYZQUAT(world_T_pelvis)
        q[7:] = joint_positions
        return q


@lru_cache(maxsize=1)
def load_robot_model() -> RobotModel:
    """CENTAURO from example-robot-data's URDF and SRDF, cached (pinocchio models are read-only for callers).

    Only the kinematic and inertial model: `example_robot_data.load` also builds the visual and collision
    geometry from the meshes, which no node uses: 1.8 s of CPU per process against 0.01 s, 3.7 s of wall time at
    load ~10 on 2 cores (bench/bench_model_load.py, 2026-12-17), spent in one C++ call that a signal cannot
    interrupt, so every node of a graph stopped in its first ~10 s outlived launch's 10 s SIGINT timeout.
    """
    try:
        from example_robot_data.robots_loader import CentauroLoader, getModelPath
    except ImportError as err:  # pragma: no cover - install problem
        raise ModelError("example-robot-data is not installed; run the README's setup") from err
    description = Path(CentauroLoader.path)
    urdf_relative = description / CentauroLoader.urdf_subpath / CentauroLoader.urdf_filename
    robots_dir = Path(getModelPath(str(urdf_relative)))
    urdf_path = (robots_dir / urdf_relative).resolve()
    srdf_path = robots_dir / description / CentauroLoader.srdf_subpath / CentauroLoader.srdf_filename
    model = pin.buildModelFromUrdf(str(urdf_path), pin.JointModelFreeFlyer())
    pin.loadReferenceConfigurations(model, str(srdf_path), False)
    if CentauroLoader.ref_posture not in model.referenceConfigurations:
        raise ModelError(f"{srdf_path} has no reference posture '{CentauroLoader.ref_posture}'")
    names = tuple(model.names[j] for j in range(2, model.njoints))
    if len(names) != model.nv - 6:
        raise ModelError(f"expected only 1-dof joints after the free flyer, got {len(names)} names for nv={model.nv}")
    q_seed = pin.normalize(model, np.array(model.referenceConfigurations[CentauroLoader.ref_posture], dtype=float))
    q = _standing_configuration(model, names, q_seed)
    mesh_dir = urdf_path.parent.parent.parent.parent  # .../share/example-robot-data (holds robots/)
    q.setflags(write=False)
    return RobotModel(urdf_path=urdf_path, model=model, joint_names=names, q_standing=q, mesh_dir=mesh_dir)


def _standing_configuration(model: pin.Model, names: tuple[str, ...], q_seed: np.ndarray) -> np.ndarray:
    """q0's arms and head with legs solved so each contact frame sits level at STANDING_FOOT_XY_M, z = 0.

    Per-leg Gauss-Newton on the 6D frame error over the five non-wheel joints, from q0's leg angles.
    """
    data = model.createData()
    q = q_seed.copy()
    q[2] = -min(_contact_z(model, data, q))
    for leg in LEG_KEYS:
        frame = model.getFrameId(CONTACT_FRAMES[leg])
        target = pin.SE3(np.eye(3), np.array([*STANDING_FOOT_XY_M[leg], 0.0]))
        dofs = [6 + names.index(j) for j in leg_joints(leg)[:5]]
        for _ in range(50):
            pin.framesForwardKinematics(model, data, q)
            error = pin.log6(data.oMf[frame].actInv(target)).vector  # (6,) local frame
            if np.linalg.norm(error) < 1e-10:
                break
            pin.computeJointJacobians(model, data, q)
            jacobian = pin.getFrameJacobian(model, data, frame, pin.LOCAL)[:, dofs]  # (6, 5)
            step = np.linalg.lstsq(jacobian, error, rcond=None)[0]
            q[[d + 1 for d in dofs]] += step
        else:
            raise ModelError(f"standing pose: leg {leg} did not converge (error {np.linalg.norm(error):.2e})")
    return q


def _contact_z(model: pin.Model, data: pin.Data, q: np.ndarray) -> list[float]:
    pin.framesForwardKinematics(model, data, q)
    return [float(data.oMf[model.getFrameId(f)].translation[2]) for f in CONTACT_FRAMES.values()]


def foot_positions(robot: RobotModel, data: pin.Data, q: np.ndarray) -> dict[str, np.ndarray]:
    """World positions (3,) of the four contact points at configuration q (runs forward kinematics)."""
    pin.framesForwardKinematics(robot.model, data, q)
    return {leg: data.oMf[robot.frame_id(frame)].translation.copy() for leg, frame in CONTACT_FRAMES.items()}
