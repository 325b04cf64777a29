"""Benchmark tasks: object randomisation, geometric success checks and scripted experts.

Two tasks, modelled on the paper's:

- ``pick_place``: pick the red cube and place it in the bowl. Success: the cube's centre is inside
  the bowl's inner cylinder (below the rim), the cube is released (no finger contact) and at rest.
- ``stack``: stack the red cube on the green cube. Success: the red cube rests on the green cube's
  top face (its centre above that face, its bottom on it), the green cube is still on the table,
  the red cube is released and both are at rest.

The experts read the simulator's true object poses (privileged) and follow a waypoint plan of
end-effector targets at the control rate; the environment interpolates between targets.
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from argus_bench.tabletop.scene import FINGER_HALF, TASK_GEOMETRY


TASK_INSTRUCTIONS = {
    "pick_place": "pick up the red cube and place it in the bowl",
    "stack": "stack the red cube on top of the green cube",
}

TASKS = tuple(TASK_GEOMETRY)

# Object placement area on the table (world x, y), inside every camera's view.
OBJ_X = (0.36, 0.64)
OBJ_Y = (-0.2, 0.2)
REST_SPEED = 0.05
"""An object counts as at rest below this linear speed (m/s)."""


def yaw_quat(yaw: float) -> np.ndarray:
    return np.array([np.cos(yaw / 2), 0.0, 0.0, np.sin(yaw / 2)])


def quat_yaw(q: np.ndarray) -> float:
    w, x, y, z = q
    return float(np.arctan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z)))


def wrap_quarter(a: float) -> float:
    """Angle modulo 90 degrees, in [-45, 45) degrees (a cube's yaw symmetry)."""
    return float((a + np.pi / 4) % (np.pi / 2) - np.pi / 4)


@dataclass
class Waypoint:
    pos: np.ndarray  # ee target, world frame (m)
    yaw: float  # ee yaw (rad)
    grip: float  # gripper command, 0 = open, 1 = closed
    speed: float = 0.4  # m/s towards pos; hold-only when pos is unchanged
    hold: int = 0  # extra control steps to wait at pos


class Expert:
    """Waypoint-following expert: ``act(env) -> action [x, y, z, yaw, grip]`` at the control rate."""

    def __init__(self, waypoints: list[Waypoint], start_pos: np.ndarray, start_yaw: float, dt: float):
        self.actions: list[np.ndarray] = []
        pos, yaw = np.asarray(start_pos, float), float(start_yaw)
        for wp in waypoints:
            dist = float(np.linalg.norm(wp.pos - pos))
            dyaw = abs(wp.yaw - yaw)
            n = max(
                int(np.ceil(dist / (wp.speed * dt) - 1e-9)),
                int(np.ceil(dyaw / (2.0 * dt) - 1e-9)),
                1 if dist > 0 else 0,
            )
            for k in range(1, n + 1):
                p = pos + (wp.pos - pos) * k / n
                y = yaw + (wp.yaw - yaw) * k / n
                self.actions.append(np.array([*p, y, wp.grip], np.float32))
            for _ in range(wp.hold):
                self.actions.append(np.array([*wp.pos, wp.yaw, wp.grip], np.float32))
            pos, yaw = np.asarray(wp.pos, float), float(wp.yaw)
        self._i = 0

    def __len__(self) -> int:
        return len(self.actions)

    @property
    def done(self) -> bool:
        return self._i >= len(self.actions)

    def act(self) -> np.ndarray:
        a = self.actions[min(self._i, len(self.actions) - 1)]
        self._i += 1
        return a.copy()


class Task:
    name: str = ""

    def __init__(self, sim) -> None:  # sim: argus_bench.tabletop.env.TabletopEnv internals
        self.sim = sim
        self.geo = TASK_GEOMETRY[self.name]
        self.instruction = TASK_INSTRUCTIONS[self.name]

    # -- helpers -----------------------------------------------------------------------------
    def _place_free(self, body: str, xy: np.ndarray, z: float, yaw: float) -> None:
        m, d = self.sim.model, self.sim.data
        adr = m.jnt_qposadr[m.body_jntadr[m.body(body).id]]
        d.qpos[adr : adr + 3] = [xy[0], xy[1], z]
        d.qpos[adr + 3 : adr + 7] = yaw_quat(yaw)

    def _sample_xy(self, rng: np.random.Generator, others: list[np.ndarray], min_dist: float) -> np.ndarray:
        for _ in range(1000):
            xy = np.array([rng.uniform(*OBJ_X), rng.uniform(*OBJ_Y)])
            if all(np.linalg.norm(xy - o) >= min_dist for o in others):
                return xy
        raise RuntimeError("could not place objects")  # pragma: no cover

    def _grasp_z(self, half: float) -> float:
        # TCP (centre of the pads) low enough to hold the cube below its middle, fingertips 6 mm above the table.
        return max(half, FINGER_HALF[2] + 0.006)

    def reset(self, rng: np.random.Generator) -> None:
        raise NotImplementedError

    def is_success(self) -> bool:
        raise NotImplementedError

    def expert(self) -> Expert:
        raise NotImplementedError

    def privileged(self) -> dict[str, np.ndarray]:
        """True object poses (for tests/debugging), body name -> [x, y, z, qw, qx, qy, qz]."""
        return {
            b: np.concatenate([self.sim.body_pos(b), self.sim.data.xquat[self.sim.model.body(b).id]])
            for b in self.bodies
        }

    bodies: tuple[str, ...] = ()


class PickPlace(Task):
    name = "pick_place"
    bodies = ("cube", "bowl")

    def reset(self, rng: np.random.Generator) -> None:
        bowl = self._sample_xy(rng, [], 0.0)
        cube = self._sample_xy(rng, [bowl], 0.17)
        m, d = self.sim.model, self.sim.data
        d.mocap_pos[m.body_mocapid[m.body("bowl").id]] = [bowl[0], bowl[1], 0.0]
        self._place_free("cube", cube, self.geo["cube_half"], rng.uniform(-np.pi, np.pi))

    def is_success(self) -> bool:
        g = self.geo
        c, b = self.sim.body_pos("cube"), self.sim.body_pos("bowl")
        inside = np.linalg.norm(c[:2] - b[:2]) < g["bowl_radius"] - 0.005 and g["bowl_wall"] < c[2] < g["bowl_height"]
        return bool(inside and not self.sim.gripper_touches("cube") and self.sim.body_speed("cube") < REST_SPEED)

    def expert(self) -> Expert:
        g, s = self.geo, self.sim
        c, b = s.body_pos("cube"), s.body_pos("bowl")
        yaw = wrap_quarter(quat_yaw(s.data.xquat[s.model.body("cube").id]))
        zg = self._grasp_z(g["cube_half"])
        below = zg - (c[2] - g["cube_half"])  # cube bottom is this far below the TCP
        z_rel = g["bowl_height"] + 0.022 + below
        wps = [
            Waypoint(np.array([c[0], c[1], 0.12]), yaw, 0.0, 0.45),
            Waypoint(np.array([c[0], c[1], zg]), yaw, 0.0, 0.18, hold=1),
            Waypoint(np.array([c[0], c[1], zg]), yaw, 1.0, 0.2, hold=3),
            Waypoint(np.array([c[0], c[1], 0.16]), yaw, 1.0, 0.25),
            Waypoint(np.array([b[0], b[1], 0.16]), yaw, 1.0, 0.4),
            Waypoint(np.array([b[0], b[1], z_rel]), yaw, 1.0, 0.18, hold=1),
            Waypoint(np.array([b[0], b[1], z_rel]), yaw, 0.0, 0.2, hold=2),
            Waypoint(np.array([b[0], b[1], 0.17]), yaw, 0.0, 0.3, hold=2),
        ]
        return Expert(wps, s.ee_pos(), s.ee_yaw(), s.dt)


class Stack(Task):
    name = "stack"
    bodies = ("cube_top", "cube_bottom")

    def reset(self, rng: np.random.Generator) -> None:
        bottom = self._sample_xy(rng, [], 0.0)
        top = self._sample_xy(rng, [bottom], 0.13)
        self._place_free("cube_bottom", bottom, self.geo["bottom_half"], rng.uniform(-np.pi, np.pi))
        self._place_free("cube_top", top, self.geo["top_half"], rng.uniform(-np.pi, np.pi))

    def is_success(self) -> bool:
        g, s = self.geo, self.sim
        t, b = s.body_pos("cube_top"), s.body_pos("cube_bottom")
        dz = t[2] - b[2] - (g["top_half"] + g["bottom_half"])
        on_top = np.linalg.norm(t[:2] - b[:2]) < g["bottom_half"] and abs(dz) < 0.006
        bottom_on_table = abs(b[2] - g["bottom_half"]) < 0.005
        rest = s.body_speed("cube_top") < REST_SPEED and s.body_speed("cube_bottom") < REST_SPEED
        return bool(on_top and bottom_on_table and rest and not s.gripper_touches("cube_top"))

    def expert(self) -> Expert:
        g, s = self.geo, self.sim
        t, b = s.body_pos("cube_top"), s.body_pos("cube_bottom")
        yaw_t = quat_yaw(s.data.xquat[s.model.body("cube_top").id])
        yaw_b = quat_yaw(s.data.xquat[s.model.body("cube_bottom").id])
        yaw = wrap_quarter(yaw_t)
        yaw_place = yaw + wrap_quarter(yaw_b - yaw_t)  # align the faces of the two cubes
        zg = self._grasp_z(g["top_half"])
        below = zg - (t[2] - g["top_half"])
        z_rel = 2 * g["bottom_half"] + 0.006 + below
        wps = [
            Waypoint(np.array([t[0], t[1], 0.12]), yaw, 0.0, 0.45),
            Waypoint(np.array([t[0], t[1], zg]), yaw, 0.0, 0.18, hold=1),
            Waypoint(np.array([t[0], t[1], zg]), yaw, 1.0, 0.2, hold=3),
            Waypoint(np.array([t[0], t[1], 0.15]), yaw, 1.0, 0.25),
            Waypoint(np.array([b[0], b[1], 0.15]), yaw_place, 1.0, 0.4),
            Waypoint(np.array([b[0], b[1], z_rel]), yaw_place, 1.0, 0.15, hold=2),
            Waypoint(np.array([b[0], b[1], z_rel]), yaw_place, 0.0, 0.2, hold=2),
            Waypoint(np.array([b[0], b[1], 0.16]), yaw_place, 0.0, 0.25, hold=2),
        ]
        return Expert(wps, s.ee_pos(), s.ee_yaw(), s.dt)


TASK_CLASSES: dict[str, type[Task]] = {"pick_place": PickPlace, "stack": Stack}
