"""MuJoCo physics twin of the quadruped: 4 legs x 3 RX-28 position servos on a free-floating body."""
import math

import mujoco
import numpy as np

from tools import fwload

CM = 0.01
RX28_STALL_NM = 3.7          # stall torque at 18.5 V
RX28_MAX_SPEED = 8.3         # rad/s, ~80 rpm no-load at the output shaft
RX28_STEP_RAD = math.radians(300.0 / 1023.0)

_CFG = fwload.load("robot_config")[0].RobotConfig()  # the firmware's geometry, one source
DEFAULT_GEOM = {
    "l1": _CFG.l1, "l2": _CFG.l2, "l3": _CFG.l3,         # cm
    "hips": [tuple(h) for h in _CFG.hips],
    "yaws_deg": list(_CFG.hip_yaw_deg),
    "foot_radius_cm": 0.8,
    "body_size_cm": (16.0, 16.0, 5.0),
    "body_mass_kg": 0.90,      # battery + board + frame; servos and links are added on top
    "servo_mass_kg": 0.072,
    "link_mass_kg": 0.020,
    "kp": 40.0,                # N m/rad: 3.7 N m at ~5 deg error (compliance margin 1, slope 32)
    "torque_nm": RX28_STALL_NM,
    "kv": 0.4,                 # N m s/rad, motor back-EMF while driven (3.7 N m / 8.9 rad/s)
    "damping": 0.05,           # N m s/rad, gearbox viscous friction (also with torque off)
    "armature": 0.003,         # kg m^2, rotor inertia x 193^2
    "frictionloss": 0.02,      # N m, gearbox static friction
    "friction": 0.8,
    # Friction constraints 100x stiffer than the normal ones (elliptic cone): a planted foot
    # holds below mu N instead of creeping (default 1: 3 mm/s of creep at 10 % of the weight).
    "impratio": 100,
}


def leg_fk(geom, leg, theta, a1, a0):
    """Foot position (metres) in the body frame for one leg, from the closed-form FK."""
    g = {**DEFAULT_GEOM, **geom}
    hx, hy, hz = (c * CM for c in g["hips"][leg])
    l1, l2, l3 = g["l1"] * CM, g["l2"] * CM, g["l3"] * CM
    u = l1 + l2 * math.cos(a1) + l3 * math.cos(a1 - a0)
    z = l2 * math.sin(a1) + l3 * math.sin(a1 - a0)
    yaw = math.radians(g["yaws_deg"][leg]) + theta
    return np.array([hx + u * math.cos(yaw), hy + u * math.sin(yaw), hz + z])


def _quat_z(angle):
    return f"{math.cos(angle / 2):.17g} 0 0 {math.sin(angle / 2):.17g}"


def build_mjcf(geom, fixed_base=False):
    """MJCF text for the robot; geometry in cm (converted to metres), `fixed_base` hangs it at 0.3 m."""
    g = {**DEFAULT_GEOM, **geom}
    l1, l2, l3 = g["l1"] * CM, g["l2"] * CM, g["l3"] * CM
    fr = g["foot_radius_cm"] * CM
    bx, by, bz = (s * CM / 2 for s in g["body_size_cm"])
    ms, ml = g["servo_mass_kg"], g["link_mass_kg"]
    sv = "0.018 0.0125 0.016"   # RX-28 half-sizes (35.6 x 50.6 x 35.5 mm, roughly)
    legs = []
    for i, ((hx, hy, hz), yaw) in enumerate(zip(g["hips"], g["yaws_deg"])):
        legs.append(f"""
      <geom name="coxa_servo{i}" type="box" size="{sv}" mass="{ms}"
            pos="{hx * CM} {hy * CM} {hz * CM}" quat="{_quat_z(math.radians(yaw))}"/>
      <body name="coxa{i}" pos="{hx * CM} {hy * CM} {hz * CM}" quat="{_quat_z(math.radians(yaw))}">
        <joint name="theta{i}" axis="0 0 1"/>
        <geom type="capsule" size="0.006" fromto="0 0 0 {l1} 0 0" mass="{ml}"/>
        <geom type="box" size="{sv}" pos="{l1} 0 0" mass="{ms}"/>
        <body name="femur{i}" pos="{l1} 0 0">
          <joint name="a1_{i}" axis="0 -1 0"/>
          <geom type="capsule" size="0.006" fromto="0 0 0 {l2} 0 0" mass="{ml}"/>
          <geom type="box" size="{sv}" pos="{l2} 0 0" mass="{ms}"/>
          <body name="tibia{i}" pos="{l2} 0 0">
            <joint name="a0_{i}" axis="0 1 0"/>
            <geom type="capsule" size="0.005" fromto="0 0 0 {l3 - fr} 0 0"
                  mass="{ml * 0.75}"/>
            <geom name="foot{i}" type="sphere" size="{fr}" pos="{l3} 0 0"
                  mass="{ml * 0.25}"/>
          </body>
        </body>
      </body>""")
    acts = "\n".join(
        f'    <position name="{j}{i}" joint="{j}{"" if j == "theta" else "_"}{i}" kp="{g["kp"]}"'
        f' kv="{g["kv"]}" forcerange="{-g["torque_nm"]} {g["torque_nm"]}"/>'
        for i in range(4) for j in ("theta", "a1", "a0"))
    base = "" if fixed_base else '<freejoint name="root"/>'
    base_pos = "0 0 0.3" if fixed_base else "0 0 0.2"
    return f"""<mujoco model="quadruped_twin">
  <compiler angle="radian" autolimits="true"/>
  <option timestep="0.001" integrator="implicitfast" gravity="0 0 -9.81" cone="elliptic"
          impratio="{g['impratio']}"/>
  <default>
    <joint damping="{g['damping']}" armature="{g['armature']}" frictionloss="{g['frictionloss']}"/>
    <geom friction="{g['friction']} 0.005 0.0001" contype="1" conaffinity="2" condim="3"
          rgba="0.2 0.2 0.25 1"/>
  </default>
  <visual>
    <global offwidth="1280" offheight="960"/>
    <headlight ambient="0.4 0.4 0.4" diffuse="0.5 0.5 0.5"/>
  </visual>
  <asset>
    <texture name="grid" type="2d" builtin="checker" width="256" height="256"
             rgb1="0.85 0.85 0.85" rgb2="0.7 0.7 0.7"/>
    <material name="grid" texture="grid" texrepeat="40 40"/>
  </asset>
  <worldbody>
    <light pos="0 0 3" dir="0 0 -1" directional="true" castshadow="false"/>
    <geom name="floor" type="plane" size="20 20 0.1" material="grid" contype="2" conaffinity="1"/>
    <body name="torso" pos="{base_pos}">
      {base}
      <geom name="body" type="box" size="{bx} {by} {bz}" mass="{g['body_mass_kg']}"
            rgba="0.3 0.45 0.7 1"/>
      <site name="imu" pos="0 0 0"/>{"".join(legs)}
    </body>
  </worldbody>
  <actuator>
{acts}
  </actuator>
  <sensor>
    <gyro name="imu_gyro" site="imu"/>
    <accelerometer name="imu_accel" site="imu"/>
  </sensor>
</mujoco>
"""


def _rpy(quat):
    """Roll, pitch, yaw (ZYX) from a w-x-y-z quaternion."""
    w, x, y, z = quat
    roll = math.atan2(2 * (w * x + y * z), 1 - 2 * (x * x + y * y))
    pitch = math.asin(max(-1.0, min(1.0, 2 * (w * y - z * x))))
    yaw = math.atan2(2 * (w * z + x * y), 1 - 2 * (y * y + z * z))
    return roll, pitch, yaw


class Twin:
    """The simulated robot: drive it with 12 goal angles (rad) per control tick, then query it."""

    FALL_TILT = math.radians(45.0)

    def __init__(self, geom=None, timestep=0.001, fixed_base=False, quantize=True):
        self.geom = {**DEFAULT_GEOM, **(geom or {})}
        self.fixed_base = fixed_base
        self.quantize = quantize
        self.model = mujoco.MjModel.from_xml_string(build_mjcf(self.geom, fixed_base))
        self.model.opt.timestep = timestep
        self.data = mujoco.MjData(self.model)
        m = self.model
        names = [f"{j}{i}" for i in range(4) for j in ("theta", "a1_", "a0_")]
        jids = [mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_JOINT, n) for n in names]
        self._qadr = np.array([m.jnt_qposadr[j] for j in jids])
        self._vadr = np.array([m.jnt_dofadr[j] for j in jids])
        self._feet = np.array([mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, f"foot{i}")
                               for i in range(4)])
        self._floor = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_GEOM, "floor")
        torso = mujoco.mj_name2id(m, mujoco.mjtObj.mjOBJ_BODY, "torso")
        self._torso = torso
        self._role = [4 if b == torso else -1 for b in m.geom_bodyid]   # 0..3 feet, 4 body
        for k, g in enumerate(self._feet):
            self._role[g] = k
        self._gain = m.actuator_gainprm[:, 0].copy()
        self._bias = m.actuator_biasprm[:, :3].copy()
        self._torque = np.ones(12, bool)
        self._goal = np.zeros(12)
        self._speed = np.full(12, RX28_MAX_SPEED)
        self.reset([0.0, 0.0, math.pi / 2] * 4)

    # ---- commands -------------------------------------------------------------------------
    def _q(self, angles):
        a = np.asarray(angles, float).reshape(12)
        return np.round(a / RX28_STEP_RAD) * RX28_STEP_RAD if self.quantize else a.copy()

    def reset(self, joint_angles, standing=True):
        """Place the robot with its lowest foot on the floor (standing) or limp on its belly."""
        m, d = self.model, self.data
        mujoco.mj_resetData(m, d)
        q = self._q(joint_angles)
        d.qpos[self._qadr] = q
        if not self.fixed_base:
            feet = [leg_fk(self.geom, i, *q[3 * i:3 * i + 3]) for i in range(4)]
            d.qpos[2] = -min(f[2] for f in feet) + self.geom["foot_radius_cm"] * CM
            d.qpos[3:7] = (1, 0, 0, 0)
        self._goal = q.copy()
        self._speed[:] = RX28_MAX_SPEED
        d.ctrl[:] = q
        self.set_torque(standing)
        mujoco.mj_forward(m, d)
        if not standing:             # drop with torque off and let it settle, then restart time
            for _ in range(int(round(1.5 / m.opt.timestep))):
                mujoco.mj_step(m, d)
            d.qvel[:] = 0
            d.time = 0.0
            d.ctrl[:] = d.qpos[self._qadr]
            self._goal = d.qpos[self._qadr].copy()
            mujoco.mj_forward(m, d)
        self._yaw = _rpy(d.qpos[3:7])[2] if not self.fixed_base else 0.0
        self._yaw_raw = self._yaw
        self._slip = 0.0
        self._rp_sq = np.zeros(2)
        self._nsamples = 0
        self._fell = False
        self._contact_prev, body_down = self._scan_contacts()
        self._armed = not body_down     # a limp start on the belly is not a fall until it stands
        self._foot_prev = d.geom_xpos[self._feet].copy()

    def set_goals(self, angles, speeds=None):
        """12 goal angles (rad) and optional 12 speed limits (rad/s; None or 0 = full speed)."""
        self._goal = self._q(angles)
        if speeds is None:
            self._speed[:] = RX28_MAX_SPEED
        else:
            s = np.abs(np.asarray(speeds, float).reshape(12))
            self._speed = np.where(s > 0, np.minimum(s, RX28_MAX_SPEED), RX28_MAX_SPEED)

    def set_torque(self, enabled):
        """Torque on/off for all (bool) or each (12 bools) servo; off = zero actuator force."""
        en = np.broadcast_to(np.asarray(enabled, bool), (12,)).copy()
        m = self.model
        m.actuator_gainprm[:, 0] = np.where(en, self._gain, 0.0)
        m.actuator_biasprm[:, :3] = np.where(en[:, None], self._bias, 0.0)
        newly_on = en & ~self._torque
        # a servo that gets torque back holds where it is, then moves to the goal at its speed
        self.data.ctrl[newly_on] = self.data.qpos[self._qadr][newly_on]
        self._torque = en

    # ---- physics ---------------------------------------------------------------------------
    def step(self, dt):
        """Advance dt seconds (rounded to whole timesteps), ramping targets at the speed limit."""
        m, d = self.model, self.data
        h = m.opt.timestep
        n = max(1, int(round(dt / h)))
        ctrl, goal, max_dq = d.ctrl, self._goal, self._speed * h
        feet, foot_prev = self._feet, self._foot_prev
        for _ in range(n):
            ctrl[:] = ctrl + np.clip(goal - ctrl, -max_dq, max_dq)
            mujoco.mj_step(m, d)
            pos = d.geom_xpos[feet]
            contact, body_down = self._scan_contacts()
            for k in range(4):
                if contact[k] and self._contact_prev[k]:
                    self._slip += math.hypot(pos[k, 0] - foot_prev[k, 0], pos[k, 1] - foot_prev[k, 1])
            foot_prev[:] = pos
            self._contact_prev = contact
            if not self.fixed_base:
                self._sample(body_down)

    def _sample(self, body_down):
        roll, pitch, yaw = _rpy(self.data.qpos[3:7])
        self._yaw += (yaw - self._yaw_raw + math.pi) % (2 * math.pi) - math.pi
        self._yaw_raw = yaw
        self._rp_sq += (roll * roll, pitch * pitch)
        self._nsamples += 1
        if not self._armed:
            self._armed = not body_down
        elif body_down or abs(roll) > self.FALL_TILT or abs(pitch) > self.FALL_TILT:
            self._fell = True

    def _scan_contacts(self):
        """([4 feet touching the floor], body touching the floor) from the current contacts."""
        feet, body = [False] * 4, False
        d = self.data
        if d.ncon:
            role = self._role
            for g1, g2 in d.contact.geom[:d.ncon].tolist():
                r = role[g2] if g1 == self._floor else role[g1] if g2 == self._floor else -1
                if r == 4:
                    body = True
                elif r >= 0:
                    feet[r] = True
        return feet, body

    # ---- queries ---------------------------------------------------------------------------
    @property
    def time(self):
        return self.data.time

    def body_pose(self):
        """(x, y, z, roll, pitch, yaw) of the body centre, world frame, yaw unwrapped."""
        d = self.data
        x, y, z = d.xpos[self._torso]
        roll, pitch, _ = _rpy(d.xquat[self._torso])
        return (float(x), float(y), float(z), roll, pitch, self._yaw)

    def joint_angles(self):
        return [float(v) for v in self.data.qpos[self._qadr]]

    def imu(self):
        """(body-frame angular rate rad/s, specific force m/s^2) at the board's IMU site."""
        s = self.data.sensordata
        return s[0:3], s[3:6]

    def joint_velocities(self):
        return [float(v) for v in self.data.qvel[self._vadr]]

    def joint_torques(self):
        """Actuator force of each servo (N m), positive in the joint's positive direction."""
        return [float(v) for v in self.data.actuator_force]

    def foot_positions(self):
        return [tuple(float(c) for c in p) for p in self.data.geom_xpos[self._feet]]

    def foot_contacts(self):
        return self._scan_contacts()[0]

    def ramping(self):
        """Per servo: True while its set point is still slewing toward the goal."""
        return [bool(v) for v in self.data.ctrl != self._goal]

    def reset_metrics(self):
        """Start slip and roll/pitch RMS afresh (e.g. once the robot stands); falls are kept."""
        self._slip = 0.0
        self._rp_sq = np.zeros(2)
        self._nsamples = 0

    def metrics(self):
        n = max(1, self._nsamples)
        roll_rms, pitch_rms = np.degrees(np.sqrt(self._rp_sq / n))
        return {"foot_slip_m": self._slip, "roll_rms_deg": float(roll_rms),
                "pitch_rms_deg": float(pitch_rms), "fell": self._fell}


class Recorder:
    """Offscreen frames of a Twin (needs MUJOCO_GL=egl or osmesa) written out as a GIF."""

    def __init__(self, twin, width=480, height=360):
        self.twin = twin
        try:
            self.renderer = mujoco.Renderer(twin.model, height, width)
        except Exception as exc:   # no GL context: say how to get one
            raise RuntimeError(f"offscreen rendering unavailable ({exc}); set MUJOCO_GL=egl "
                               "or MUJOCO_GL=osmesa and install the matching GL library") from exc
        self.camera = mujoco.MjvCamera()
        self.camera.distance, self.camera.elevation, self.camera.azimuth = 0.8, -25.0, 135.0
        self.frames = []

    def capture(self):
        x, y, z = self.twin.body_pose()[:3]
        self.camera.lookat[:] = (x, y, max(z, 0.05))
        self.renderer.update_scene(self.twin.data, self.camera)
        self.frames.append(self.renderer.render().copy())

    def save_gif(self, path, fps=25):
        from PIL import Image
        if not self.frames:
            raise ValueError("no frames captured")
        imgs = [Image.fromarray(f) for f in self.frames]
        imgs[0].save(path, save_all=True, append_images=imgs[1:], duration=int(1000 / fps), loop=0)
        return path

    def close(self):
        self.renderer.close()
