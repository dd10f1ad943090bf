"""The pusher of the pybullet world and its push motion: `SimPusher`, mixed into
`pushaff.sim.world.SimWorld`, and `SimPushResult`, one executed push.

The pusher's fixed base is re-placed for every push: origin at the start, x joint along
the push. The x motor then runs at push_speed to the end point (one command per push)
while the y motor only holds the line: an exactly straight path in any direction, which
per-axis speed limits in world x/y do not give. Why it is built so:
docs/reference/simulator.md.
"""

from __future__ import annotations

import math
from dataclasses import dataclass

import numpy as np
import pybullet as p

from pushaff.core.geometry import Frame, interpolate_pose
from pushaff.sim.bodies import urdf_origin


@dataclass
class SimPushResult:
    """One executed push (world frame). Poses are of the outline frame (x, y, theta)."""

    start: np.ndarray  # (2,) pusher centre at the start
    end: np.ndarray  # (2,) pusher centre at the end (backed off by cfg.release)
    pose: np.ndarray  # (3,) object pose after the object came to rest
    poses_at: np.ndarray  # (len(record_at), 3) object pose when the pusher had travelled d
    record_at: tuple[float, ...]
    touched: bool  # the pusher touched the object at some point
    contact_lost: bool  # never touched, or no contact for the last `lost_distance`+
    path: np.ndarray  # (T, 2) pusher centre after each step
    duration: float  # simulated seconds, settling included
    start_distance: float  # pusher-object distance at the start (< 0: started inside)
    min_distance: float  # smallest pusher-object contact distance seen (penetration < 0)
    stopped_early: bool = False  # ended by stop_on_lost

class SimPusher:
    """The pusher half of `SimWorld`: building the pusher body, placing and driving it,
    and whole pushes. Uses the world's client (`call`), config and object."""

    def _make_pusher(self) -> int:
        c = self.cfg
        zc = c.pusher_gap + c.pusher_length / 2
        geo = f'<cylinder radius="{c.pusher_radius:.9g}" length="{c.pusher_length:.9g}"/>'
        slider = ('<inertial><mass value="0.1"/><inertia ixx="1e-5" iyy="1e-5" izz="1e-5" '
                  'ixy="0" ixz="0" iyz="0"/></inertial>')
        tip = (f'<inertial>{urdf_origin((0, 0, zc))}<mass value="{c.pusher_mass:.9g}"/>'
               '<inertia ixx="1e-6" iyy="1e-6" izz="1e-6" ixy="0" ixz="0" iyz="0"/></inertial>'
               f'<visual>{urdf_origin((0, 0, zc))}<geometry>{geo}</geometry><material name="tip">'
               '<color rgba="0.15 0.15 0.18 1"/></material></visual>'
               f'<collision>{urdf_origin((0, 0, zc))}<geometry>{geo}</geometry></collision>')

        def joint(name, parent, child, axis):
            return (f'<joint name="{name}" type="prismatic"><parent link="{parent}"/>'
                    f'<child link="{child}"/><axis xyz="{axis}"/>{urdf_origin((0, 0, 0))}'
                    '<limit lower="-100" upper="100" effort="1000" velocity="10"/></joint>')

        urdf = ('<robot name="pusher"><link name="world"/>'
                f'<link name="px">{slider}</link><link name="py">{slider}</link>'
                f'<link name="tip">{tip}</link>'
                + joint("x", "world", "px", "1 0 0") + joint("y", "px", "py", "0 1 0")
                + joint("z", "py", "tip", "0 0 1") + '</robot>')
        path = self._tmp / "pusher.urdf"
        path.write_text(urdf)
        # implicit cylinder: the default convex-hull cylinder is inflated by the margin
        body = self.call(p.loadURDF, str(path), useFixedBase=True,
                         flags=p.URDF_USE_IMPLICIT_CYLINDER)
        self.tip_link = 2
        self.call(p.setCollisionFilterPair, body, self.table, self.tip_link, -1, 0)
        weak = c.pusher_mass * c.gravity + c.pusher_z_force
        self.call(p.setJointMotorControl2, body, 2, p.POSITION_CONTROL, targetPosition=0.0,
                  force=weak, positionGain=1.0)
        return body

    def pusher_xy(self) -> np.ndarray:
        return self._pusher_state()[1]

    def pusher_parked(self) -> bool:
        return bool(np.allclose(self.pusher_xy(), self.cfg.park_xy, atol=1e-6))

    def _teleport_pusher(self, xy, direction=(1.0, 0.0)) -> None:
        """Put the pusher at rest at `xy`, its x joint along `direction`."""
        d = np.asarray(direction, float)
        self._pusher_origin = np.array(xy, float)
        self._pusher_dir = d / np.hypot(*d)
        yaw = math.atan2(self._pusher_dir[1], self._pusher_dir[0])
        self.call(p.resetBasePositionAndOrientation, self.pusher, [xy[0], xy[1], 0.0],
                  self.call(p.getQuaternionFromEuler, [0, 0, yaw]))
        for j in range(3):
            self.call(p.resetJointState, self.pusher, j, 0.0, 0.0)
        self._command_pusher(0.0)
        if self.obj is not None:  # drop contacts cached before the jump (ejections)
            self.call(p.setCollisionFilterPair, self.pusher, self.obj, self.tip_link, -1, 0)
            self.call(p.setCollisionFilterPair, self.pusher, self.obj, self.tip_link, -1, 1)

    def _command_pusher(self, travel: float, speed: float | None = None) -> None:
        """Drive the pusher to `travel` along its line at `speed` (default: stop there)."""
        speed = self.cfg.push_speed if speed is None else speed
        # positionGain 1: head for the target at maxVelocity and stop on it; the y motor
        # may correct drift off the line at 1 % of the push speed
        c = self.cfg
        lateral = c.pusher_max_force if c.pusher_lateral_force is None else \
            c.pusher_lateral_force
        for j, target, vmax, force in ((0, travel, speed, c.pusher_max_force),
                                       (1, 0.0, c.pusher_lateral_return * c.push_speed,
                                        lateral)):
            self.call(p.setJointMotorControl2, self.pusher, j, p.POSITION_CONTROL,
                      targetPosition=float(target), targetVelocity=0.0, positionGain=1.0,
                      velocityGain=1.0, maxVelocity=float(vmax), force=float(force))

    def _pusher_state(self) -> tuple[float, np.ndarray]:
        """(travel along the push line, world xy) of the pusher centre."""
        (x, _, _, _), (y, _, _, _) = self.call(p.getJointStates, self.pusher, [0, 1])
        o, (c, s) = self._pusher_origin, self._pusher_dir
        return x, np.array([o[0] + c * x - s * y, o[1] + s * x + c * y])

    def park_pusher(self) -> None:
        """Move the pusher out of the way and out of the camera's view."""
        self._teleport_pusher(self.cfg.park_xy)

    def pusher_object_distance(self, max_distance: float = 0.05) -> float:
        """Signed closest distance between pusher and object (inf if farther)."""
        pts = self.call(p.getClosestPoints, self.pusher, self.obj, max_distance,
                        linkIndexA=self.tip_link)
        return min((c[8] for c in pts), default=math.inf)

    def _contact(self) -> tuple[float, float]:
        """(total normal force, smallest distance) of the pusher-object contacts now."""
        pts = self.call(p.getContactPoints, self.pusher, self.obj, self.tip_link, -1)
        if not pts:
            return 0.0, math.inf
        return sum(c[9] for c in pts), min(c[8] for c in pts)

    # ---- pushing ---------------------------------------------------------------------

    def push(self, start_xy, u, record_at=(0.01,), stop_on_lost: bool = False,
             callback=None) -> SimPushResult:
        """Place the pusher centre at `start_xy` (outside the object, else ValueError),
        move it by `u` at `push_speed`, and let the object come to rest.

        `poses_at[i]` is the object pose when the pusher had travelled `record_at[i]`
        from `start_xy` (interpolated between steps; the final pose if it never got that
        far). `callback(world)` runs after every step (diagnostics, tests); with
        `cfg.align_pushes` it sees the scene in the push frame.

        With `cfg.align_pushes`, the object (at rest) is first moved into a frame whose
        x axis is the push direction, and back afterwards. Bullet's friction is not
        isotropic in the world's x/y (centred pushes on a square turned 1-2 deg when
        heading 30 or 60 deg off the x axis, at 120 or 480 Hz alike, against 0.004 deg
        along x); aligned, a push's outcome relative to the object no longer depends on
        where it heads in the world.
        """
        self._require_object()
        start, u = np.asarray(start_xy, float), np.asarray(u, float)
        length = float(np.hypot(*u))
        self._teleport_pusher(start)
        if self.pusher_object_distance() < -1e-4:  # the jump would kick the object away
            self.park_pusher()
            raise ValueError(f"SimWorld.push: the pusher at {start} overlaps the object; "
                             "start outside it (SimRig.plan_start backs off)")
        align = self.cfg.align_pushes and length > 0
        frame = self.push_frame(start, u)
        self._place_object(frame.to_local(self.object_pose()))
        self._teleport_pusher(frame.point_to_local(start), frame.dir_to_local(u)
                              if length > 0 else (1.0, 0.0))
        res = self._run_push(length, tuple(float(d) for d in record_at), stop_on_lost,
                             callback)
        if align:  # back to the world: the object rests, the pusher stays where it ended
            self._place_object(frame.to_world(res.pose))
            end_travel = self._pusher_state()[0]
            self._teleport_pusher(start, u)
            self.call(p.resetJointState, self.pusher, 0, end_travel, 0.0)
            self._command_pusher(end_travel)
        res.start = start
        res.pose = frame.to_world(res.pose)
        res.poses_at = np.array([frame.to_world(q) for q in res.poses_at]).reshape(-1, 3)
        res.path = frame.point_to_world(res.path)
        res.end = frame.point_to_world(res.end)
        return res

    def push_frame(self, start_xy, u) -> Frame:
        """The frame `push` runs a push from `start_xy` by `u` in (the world's own without
        `cfg.align_pushes`): `to_world` / `point_to_world` turn what a step callback sees
        back into the world."""
        start, u = np.asarray(start_xy, float), np.asarray(u, float)
        if self.cfg.align_pushes and float(np.hypot(*u)) > 0:
            return Frame(start, math.atan2(u[1], u[0]))
        return Frame(np.zeros(2), 0.0)

    def pusher_travel(self) -> float:
        """How far the pusher has gone along its current push line."""
        return self._pusher_state()[0]

    def _run_push(self, length, record_at, stop_on_lost, callback) -> SimPushResult:
        """Drive the pusher (already placed) `length` along its line; see `push`."""
        c = self.cfg
        start_distance = self.pusher_object_distance()
        self._command_pusher(length)
        max_steps = int(math.ceil(length / c.push_speed / c.time_step)) + 20 if length else 0
        joints, recorded = [], [None] * len(record_at)
        prev_pose, prev_travel = self.object_pose(), 0.0
        touched, last_contact, min_dist, stopped, steps = False, 0.0, math.inf, False, 0
        # per step only the pusher's joints and contacts are read, by direct pybullet calls
        # (pose, state and contact helpers every step took ~30 % of a push); the object
        # pose only within `window` of a pending record point, where the interpolation
        # needs it (the pusher moves <= push_speed * time_step a step: the same poses)
        cid, pusher, obj, tip, f_min = self.cid, self.pusher, self.obj, self.tip_link, \
            c.contact_force
        step, joint_states, contact_points = p.stepSimulation, p.getJointStates, \
            p.getContactPoints
        window = 4.0 * c.push_speed * c.time_step
        pending = sorted(range(len(record_at)), key=lambda i: record_at[i])
        end, lost_d, joint_ids, append = length - 1e-7, c.lost_distance, (0, 1), joints.append
        while steps < max_steps:  # positional physicsClientId: faster argument parsing
            step(cid)
            steps += 1
            (travel, _, _, _), (lateral, _, _, _) = joint_states(pusher, joint_ids, cid)
            pts = contact_points(pusher, obj, tip, -1, cid)
            if pts:
                if len(pts) == 1:
                    dist, force = pts[0][8], pts[0][9]
                else:
                    dist, force = min(q[8] for q in pts), sum(q[9] for q in pts)
                if dist < min_dist:
                    min_dist = dist
                if force > f_min:
                    touched, last_contact = True, travel
            if pending and travel >= record_at[pending[0]] - window:
                pose = self.object_pose()
                while pending and travel >= record_at[pending[0]]:
                    i = pending.pop(0)
                    recorded[i] = _interp_pose(prev_pose, pose, prev_travel, travel,
                                               record_at[i])
                prev_pose, prev_travel = pose, travel
            append((travel, lateral))
            if callback is not None:
                callback(self)
            if travel >= end:
                break
            if stop_on_lost and touched and travel - last_contact > lost_d:
                self._command_pusher(travel)  # halt where it is
                stopped = True
                break
        steps += self._settle(callback)
        end_travel = self._pusher_state()[0]
        lost = (not touched) or (end_travel - last_contact > c.lost_distance)
        steps += self._release(end_travel, callback)
        end_xy = self._pusher_state()[1]
        pose = self.object_pose()
        poses_at = np.array([pose if r is None else r for r in recorded]).reshape(-1, 3)
        return SimPushResult(start=self._pusher_origin.copy(), end=end_xy, pose=pose,
                             poses_at=poses_at, record_at=record_at, touched=touched,
                             contact_lost=bool(lost), path=self._joints_to_xy(joints),
                             duration=steps * c.time_step, start_distance=start_distance,
                             min_distance=min_dist, stopped_early=stopped)

    def _joints_to_xy(self, joints) -> np.ndarray:
        """World xy (T, 2) of the pusher centre from (travel, lateral) joint positions."""
        j = np.array(joints, float).reshape(-1, 2)
        o, (c, s) = self._pusher_origin, self._pusher_dir
        return np.stack([o[0] + c * j[:, 0] - s * j[:, 1], o[1] + s * j[:, 0] + c * j[:, 1]],
                        axis=1)

    def _release(self, travel: float, callback=None) -> int:
        """Back the pusher off by `release` so the soft contact's compression (~0.2 mm at
        mu m g) no longer pushes; otherwise the object creeps on after the push, and
        re-made contacts (after a teleport) push it again. Returns the steps."""
        c = self.cfg
        if c.release <= 0 or self._contact()[0] <= 0:
            return 0
        self._command_pusher(travel - c.release)
        n = int(math.ceil(c.release / c.push_speed / c.time_step)) + 1
        for _ in range(n):
            self.call(p.stepSimulation)
            if callback is not None:
                callback(self)
        return n + self._settle(callback)

    def _settle(self, callback=None) -> int:
        """Step until the object rests (quasi-static end of a push); returns the steps."""
        c = self.cfg
        n_max = int(math.ceil(c.settle_time / c.time_step))
        cid, obj, vmax = self.cid, self.obj, c.settle_speed
        for n in range(1, n_max + 1):
            p.stepSimulation(physicsClientId=cid)
            if callback is not None:
                callback(self)
            v, w = p.getBaseVelocity(obj, physicsClientId=cid)
            if math.hypot(v[0], v[1]) < vmax and abs(w[2]) * 0.05 < vmax:
                return n
        return n_max


def _interp_pose(p0: np.ndarray, p1: np.ndarray, t0: float, t1: float, t: float) -> np.ndarray:
    """Pose at travel t between two steps (angles unwrapped)."""
    return interpolate_pose(p0, p1, 0.0 if t1 <= t0 else (t - t0) / (t1 - t0))
