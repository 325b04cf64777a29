"""MJCF of the tabletop scene: table, mocap-driven parallel-jaw gripper, task objects, two cameras.

World frame = robot base frame (metres, z up). The table top is the plane z = 0; the robot base
(a visual pedestal, the gripper has no arm) sits at the origin on the near edge of the table, and
the workspace is in front of it, centred at ``WORKSPACE_CENTER``.

The gripper is a free body welded to a mocap body (``gripper_target``); the environment moves the
mocap body, the weld pulls the gripper along, and the two fingers are one position-controlled
slide pair (coupled by an equality). This keeps the expert simple and the physics stable.
"""

from __future__ import annotations

import numpy as np

from argus_bench.cameras import CAMERA_NAMES  # noqa: F401  (this module's API)

WORKSPACE_CENTER = np.array([0.5, 0.0, 0.0])
"""Point every camera looks at (on the table top), metres in the world frame."""

TABLE_X = (0.05, 0.95)
TABLE_Y = (-0.5, 0.5)
TABLE_THICKNESS = 0.04
FLOOR_Z = -0.75

FINGER_MAX = 0.045
"""Travel of each finger (m); the gripper opening is twice this at most."""
FINGER_HALF = (0.010, 0.006, 0.026)
"""Finger box half-sizes (x along the jaw, y across it, z along it)."""
PALM_Z = FINGER_HALF[2] + 0.014
"""Height of the palm centre above the tool-centre point (TCP = centre of the finger pads)."""

TASK_GEOMETRY: dict[str, dict[str, float]] = {
    "pick_place": {"cube_half": 0.02, "bowl_radius": 0.065, "bowl_height": 0.05, "bowl_wall": 0.008},
    "stack": {"top_half": 0.02, "bottom_half": 0.025},
}
"""Object sizes of each task's scene (m); the tasks' success checks and experts read the same numbers."""


_COLORS = {
    "red": "0.85 0.15 0.12 1",
    "green": "0.15 0.65 0.25 1",
    "blue": "0.15 0.35 0.85 1",
    "yellow": "0.95 0.8 0.15 1",
    "bowl": "0.9 0.9 0.92 1",
}


def _assets() -> str:
    return """
  <asset>
    <texture name="sky" type="skybox" builtin="gradient" rgb1="0.62 0.72 0.85" rgb2="0.25 0.3 0.4" width="64" height="64"/>
    <texture name="floor" type="2d" builtin="checker" rgb1="0.32 0.33 0.36" rgb2="0.42 0.43 0.46" width="128" height="128"/>
    <material name="floor" texture="floor" texrepeat="8 8" reflectance="0"/>
    <!-- a low-contrast checker: gives the table texture for multi-view geometry and keeps PNGs cheap to
         encode (a noisy texture made lerobot's PNG writer 4x slower) -->
    <texture name="wood" type="2d" builtin="checker" rgb1="0.62 0.47 0.32" rgb2="0.54 0.4 0.27" width="256" height="256"/>
    <material name="table" texture="wood" texrepeat="4 4" texuniform="false" reflectance="0"/>
    <material name="metal" rgba="0.55 0.57 0.6 1" reflectance="0"/>
    <material name="pad" rgba="0.15 0.15 0.17 1" reflectance="0"/>
  </asset>"""


def _gripper() -> str:
    fx, fy, fz = FINGER_HALF
    return f"""
    <body name="gripper_target" mocap="true" pos="0.35 0 0.25"/>
    <body name="gripper" pos="0.35 0 0.25" gravcomp="1">
      <freejoint name="gripper_free"/>
      <inertial pos="0 0 {PALM_Z}" mass="0.5" diaginertia="0.002 0.002 0.002"/>
      <site name="tcp" pos="0 0 0" size="0.004" rgba="1 0 0 0" group="3"/>
      <geom name="palm" type="box" size="0.016 0.062 0.012" pos="0 0 {PALM_Z}" material="metal"/>
      <geom name="wrist" type="cylinder" size="0.018 0.04" pos="0 0 {PALM_Z + 0.05}" material="metal" contype="0" conaffinity="0"/>
      <body name="finger_l" pos="0 0 0" gravcomp="1">
        <joint name="finger_l" type="slide" axis="0 1 0" range="0 {FINGER_MAX}" damping="2" armature="0.01"/>
        <geom name="finger_l" type="box" size="{fx} {fy} {fz}" pos="0 {fy} 0" material="pad" mass="0.04"
              friction="1.5 0.02 0.001" condim="4" solref="0.005 1"/>
      </body>
      <body name="finger_r" pos="0 0 0" gravcomp="1">
        <joint name="finger_r" type="slide" axis="0 -1 0" range="0 {FINGER_MAX}" damping="2" armature="0.01"/>
        <geom name="finger_r" type="box" size="{fx} {fy} {fz}" pos="0 {-fy} 0" material="pad" mass="0.04"
              friction="1.5 0.02 0.001" condim="4" solref="0.005 1"/>
      </body>
    </body>"""


def _cube(name: str, half: float, color: str, mass: float = 0.05) -> str:
    return f"""
    <body name="{name}" pos="0.5 0 {half}">
      <freejoint name="{name}"/>
      <geom name="{name}" type="box" size="{half} {half} {half}" rgba="{_COLORS[color]}" mass="{mass}"
            friction="1.0 0.01 0.001" condim="4"/>
    </body>"""


def _bowl(radius: float, height: float, wall: float, n_seg: int = 16) -> str:
    """Open cylindrical cup of inner radius ``radius`` made of box walls (a mocap body: static)."""
    seg_half = (radius + wall) * np.tan(np.pi / n_seg) + 0.001
    geoms = [
        f'<geom name="bowl_bottom" type="cylinder" size="{radius + wall} {wall / 2}" pos="0 0 {wall / 2}" '
        f'rgba="{_COLORS["bowl"]}"/>'
    ]
    for i in range(n_seg):
        a = 2 * np.pi * i / n_seg
        r = radius + wall / 2
        geoms.append(
            f'<geom name="bowl_wall{i}" type="box" size="{wall / 2} {seg_half:.5f} {height / 2}" '
            f'pos="{r * np.cos(a):.5f} {r * np.sin(a):.5f} {height / 2}" euler="0 0 {a:.5f}" '
            f'rgba="{_COLORS["bowl"]}"/>'
        )
    body = "\n      ".join(geoms)
    return f"""
    <body name="bowl" mocap="true" pos="0.5 0.15 0">
      {body}
    </body>"""


def build_xml(task: str, image_size: tuple[int, int] = (128, 128), fovy: float = 45.0, shadows: bool = False) -> str:
    """MJCF string of the scene for ``task`` (``"pick_place"`` or ``"stack"``)."""
    geo = TASK_GEOMETRY[task]
    if task == "pick_place":
        objects = _cube("cube", geo["cube_half"], "red") + _bowl(
            geo["bowl_radius"], geo["bowl_height"], geo["bowl_wall"]
        )
    elif task == "stack":
        objects = _cube("cube_top", geo["top_half"], "red") + _cube("cube_bottom", geo["bottom_half"], "green", 0.08)
    else:  # pragma: no cover - guarded by TASK_GEOMETRY
        raise ValueError(f"task must be one of {sorted(TASK_GEOMETRY)}; got {task!r}")

    h, w = image_size
    tx0, tx1 = TABLE_X
    ty0, ty1 = TABLE_Y
    tcx, tcy = (tx0 + tx1) / 2, (ty0 + ty1) / 2
    thx, thy = (tx1 - tx0) / 2, (ty1 - ty0) / 2
    leg_h = (-FLOOR_Z - TABLE_THICKNESS) / 2
    legs = "\n    ".join(
        f'<geom type="box" size="0.025 0.025 {leg_h:.4f}" pos="{x:.3f} {y:.3f} {FLOOR_Z + leg_h:.4f}" '
        f'material="table" contype="0" conaffinity="0"/>'
        for x in (tx0 + 0.05, tx1 - 0.05)
        for y in (ty0 + 0.05, ty1 - 0.05)
    )
    shadow = "true" if shadows else "false"
    cams = "\n    ".join(
        f'<camera name="{n}" pos="1.2 {0.2 * i} 0.6" xyaxes="0 1 0 -0.5 0 0.86" fovy="{fovy}"/>'
        for i, n in enumerate(CAMERA_NAMES)
    )
    return f"""<mujoco model="argus_bench_{task}">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.002" integrator="implicitfast" cone="elliptic" impratio="10"/>
  <statistic extent="1.5" center="0.5 0 0"/>
  <visual>
    <global offwidth="{w}" offheight="{h}" fovy="{fovy}"/>
    <quality shadowsize="{1024 if shadows else 0}" offsamples="0" numquads="1" numslices="16" numstacks="8"/>
    <map znear="0.01" zfar="6"/>
    <headlight ambient="0.35 0.35 0.35" diffuse="0.45 0.45 0.45" specular="0.05 0.05 0.05"/>
  </visual>
  {_assets()}
  <worldbody>
    <light name="key" pos="0.4 -0.6 1.6" dir="0.05 0.35 -1" directional="true" diffuse="0.5 0.5 0.5" castshadow="{shadow}"/>
    <geom name="floor" type="plane" size="4 4 0.1" pos="0 0 {FLOOR_Z}" material="floor"/>
    <geom name="table" type="box" size="{thx} {thy} {TABLE_THICKNESS / 2}" pos="{tcx} {tcy} {-TABLE_THICKNESS / 2}"
          material="table" friction="0.8 0.01 0.001"/>
    {legs}
    <geom name="robot_base" type="cylinder" size="0.07 0.05" pos="0 0 0.05" material="metal" contype="0" conaffinity="0"/>
    {cams}
    {_gripper()}
    {objects}
  </worldbody>
  <contact>
    <exclude body1="finger_l" body2="finger_r"/>
  </contact>
  <equality>
    <weld name="gripper_weld" body1="gripper_target" body2="gripper" solref="0.01 1"/>
    <joint name="finger_sync" joint1="finger_l" joint2="finger_r" polycoef="0 1 0 0 0"/>
  </equality>
  <actuator>
    <position name="fingers" joint="finger_l" kp="400" ctrlrange="0 {FINGER_MAX}" forcerange="-12 12"/>
  </actuator>
</mujoco>
"""
