"""Draws one replay frame: the robot at the recorded joint angles and true pelvis pose in the MuJoCo model the
simulator uses (sim_bridge.mujoco_model.build_spec, the same URDF), with the method's overlays as scene geoms.

Import after gl_backend.select_gl_backend(): importing mujoco fixes the OpenGL platform.
"""

from __future__ import annotations

from collections.abc import Collection
from dataclasses import dataclass

import mujoco
import numpy as np

from centauro_payload_walk.errors import RenderError
from centauro_payload_walk.render.replay import ReplayFrame
from centauro_payload_walk.robot_model import RobotModel, load_robot_model
from centauro_payload_walk.terrain import Terrain
from sim_bridge.mujoco_model import SimModelConfig, build_spec

OVERLAY_RGBA = {  # distinct hues, so a pixel test can tell them from the robot (black / brown) and the floor (grey)
    "support_polygon": (0.05, 0.85, 0.1, 1.0),
    "zmp": (1.0, 0.0, 1.0, 1.0),
    "com_projection": (1.0, 0.85, 0.0, 1.0),
    "footholds": (1.0, 0.4, 0.0, 1.0),
}
OVERLAYS = tuple(OVERLAY_RGBA)
_LIFT_M = 0.006  # overlays sit this far above the ground they mark, so the floor does not hide them


@dataclass(frozen=True)
class CameraView:
    """A camera that follows the pelvis: MuJoCo free camera angles (azimuth 0 looks along +x)."""

    distance_m: float = 3.0
    azimuth_deg: float = 235.0  # from the front left
    elevation_deg: float = -22.0
    lookat_height_m: float = 0.4


class SceneRenderer:
    def __init__(self, width: int, height: int, view: CameraView | None = None, robot: RobotModel | None = None,
                 terrain: Terrain | None = None) -> None:
        robot = robot or load_robot_model()
        spec = build_spec(robot, SimModelConfig(terrain=terrain or Terrain()))
        spec.compiler.discardvisual = False  # keeps the payload spheres and the textures below (URDF visuals stay out)
        _checker_floor(spec)
        self.model = spec.compile()
        self.model.vis.headlight.ambient[:] = 0.45
        self.model.vis.headlight.diffuse[:] = 0.5
        self.model.vis.headlight.specular[:] = 0.1
        self.model.vis.global_.offwidth = max(width, int(self.model.vis.global_.offwidth))
        self.model.vis.global_.offheight = max(height, int(self.model.vis.global_.offheight))
        self._data = mujoco.MjData(self.model)
        addresses = []
        for name in robot.joint_names:
            joint_id = mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, name)
            if joint_id < 0:
                raise RenderError(f"joint {name} is not in the MuJoCo model")
            addresses.append(int(self.model.jnt_qposadr[joint_id]))
        self._joint_qpos = np.array(addresses)
        self._root_qpos = int(self.model.jnt_qposadr[mujoco.mj_name2id(self.model, mujoco.mjtObj.mjOBJ_JOINT, "root")])
        try:
            self._renderer = mujoco.Renderer(self.model, height, width)
        except Exception as err:  # mujoco raises assorted errors when no GL context can be made
            raise RenderError(f"cannot create a {width} x {height} offscreen renderer: {err}") from err
        self.width, self.height = width, height
        self.view = view or CameraView()
        self._camera = mujoco.MjvCamera()
        self._camera.distance = self.view.distance_m
        self._camera.azimuth = self.view.azimuth_deg
        self._camera.elevation = self.view.elevation_deg

    def render(self, frame: ReplayFrame, overlays: Collection[str] = OVERLAYS) -> np.ndarray:
        """(height, width, 3) uint8 image of `frame` with the named overlays."""
        root = self._root_qpos
        self._data.qpos[root:root + 3] = frame.pelvis_position_m
        x, y, z, w = frame.pelvis_orientation_xyzw
        self._data.qpos[root + 3:root + 7] = (w, x, y, z)  # MuJoCo quaternions are wxyz
        self._data.qpos[self._joint_qpos] = frame.joint_positions_rad
        mujoco.mj_kinematics(self.model, self._data)
        self._camera.lookat[:] = (frame.pelvis_position_m[0], frame.pelvis_position_m[1], self.view.lookat_height_m)
        self._renderer.update_scene(self._data, self._camera)
        scene = self._renderer.scene
        scene.flags[mujoco.mjtRndFlag.mjRND_SHADOW] = 0  # software GL: shadows triple the frame time
        scene.flags[mujoco.mjtRndFlag.mjRND_REFLECTION] = 0
        self._draw_overlays(scene, frame, set(overlays))
        return self._renderer.render()

    def project(self, point_m: np.ndarray) -> tuple[float, float] | None:
        """Pixel (column, row) of a world point in the last rendered image; None if behind the camera."""
        camera = self._renderer.scene.camera[0]
        forward, up = np.asarray(camera.forward, dtype=float), np.asarray(camera.up, dtype=float)
        right = np.cross(forward, up)
        relative = np.asarray(point_m, dtype=float) - np.asarray(camera.pos, dtype=float)
        depth = float(relative @ forward)
        if depth <= 0.0:
            return None
        half_height = 0.5 * (camera.frustum_top - camera.frustum_bottom)
        half_width = half_height * self.width / self.height
        x = (relative @ right) / depth * camera.frustum_near
        y = (relative @ up) / depth * camera.frustum_near
        column = (x - camera.frustum_center + half_width) / (2 * half_width) * self.width
        row = (1.0 - (y - camera.frustum_bottom) / (2 * half_height)) * self.height
        return float(column), float(row)

    def close(self) -> None:
        self._renderer.close()

    def _draw_overlays(self, scene: mujoco.MjvScene, frame: ReplayFrame, overlays: set[str]) -> None:
        polygon = frame.support_polygon_m
        ground_z = float(np.mean(polygon[:, 2])) if polygon is not None and len(polygon) else 0.0
        if "support_polygon" in overlays and polygon is not None and len(polygon) >= 2:
            lifted = polygon + np.array([0.0, 0.0, _LIFT_M])
            for a, b in zip(lifted, np.roll(lifted, -1, axis=0)):
                _segment(scene, a, b, 0.012, OVERLAY_RGBA["support_polygon"])
        if "footholds" in overlays and frame.footholds_m is not None:
            for foothold in frame.footholds_m:
                _disc(scene, foothold + np.array([0.0, 0.0, _LIFT_M]), 0.06, OVERLAY_RGBA["footholds"])
        if "com_projection" in overlays and frame.com_m is not None:
            ground = np.array([frame.com_m[0], frame.com_m[1], ground_z + 2 * _LIFT_M])
            _disc(scene, ground, 0.05, OVERLAY_RGBA["com_projection"])
            _segment(scene, frame.com_m, ground, 0.006, OVERLAY_RGBA["com_projection"])
        if "zmp" in overlays and frame.zmp_m is not None:
            _add(scene, mujoco.mjtGeom.mjGEOM_SPHERE, np.array([0.04, 0.0, 0.0]),
                 frame.zmp_m + np.array([0.0, 0.0, 0.04]), OVERLAY_RGBA["zmp"])


def _checker_floor(spec: mujoco.MjSpec) -> None:
    """A 0.5 m checker on the floor, so the walking speed can be seen, and a sky (rendering only)."""
    spec.add_texture(name="sky", type=mujoco.mjtTexture.mjTEXTURE_SKYBOX, builtin=mujoco.mjtBuiltin.mjBUILTIN_GRADIENT,
                     rgb1=[0.55, 0.65, 0.8], rgb2=[0.1, 0.1, 0.15], width=64, height=64)
    spec.add_texture(name="floor_checker", type=mujoco.mjtTexture.mjTEXTURE_2D,
                     builtin=mujoco.mjtBuiltin.mjBUILTIN_CHECKER, rgb1=[0.78, 0.78, 0.78], rgb2=[0.62, 0.62, 0.62],
                     width=64, height=64)
    material = spec.add_material(name="floor_checker", texrepeat=[1.0, 1.0], texuniform=True)
    material.textures[mujoco.mjtTextureRole.mjTEXROLE_RGB] = "floor_checker"
    for geom in spec.geoms:
        if geom.name == "floor":
            geom.material = "floor_checker"
            geom.rgba = [1.0, 1.0, 1.0, 1.0]


def _add(scene: mujoco.MjvScene, kind: int, size: np.ndarray, position: np.ndarray,
         rgba: tuple[float, ...]) -> mujoco.MjvGeom | None:
    if scene.ngeom >= scene.maxgeom:
        return None
    geom = scene.geoms[scene.ngeom]
    mujoco.mjv_initGeom(geom, kind, size, position, np.eye(3).ravel(), np.asarray(rgba, dtype=np.float32))
    scene.ngeom += 1
    return geom


def _segment(scene: mujoco.MjvScene, a: np.ndarray, b: np.ndarray, radius_m: float, rgba: tuple[float, ...]) -> None:
    geom = _add(scene, mujoco.mjtGeom.mjGEOM_CAPSULE, np.zeros(3), np.zeros(3), rgba)
    if geom is not None:
        mujoco.mjv_connector(geom, mujoco.mjtGeom.mjGEOM_CAPSULE, radius_m, np.asarray(a, float), np.asarray(b, float))


def _disc(scene: mujoco.MjvScene, centre: np.ndarray, radius_m: float, rgba: tuple[float, ...]) -> None:
    _add(scene, mujoco.mjtGeom.mjGEOM_CYLINDER, np.array([radius_m, 0.003, 0.0]), centre, rgba)
