"""Calibration and servo-health commands from the phone (calib, jog, set, teach, capture, ...)."""
import bt_cmd
import calib_store
import health
import ik
import rx28
from robot_config import N_SERVOS

MANUAL = "manual"  # single servos moved by hand commands (set/jog); no IK
TEACH = "teach"    # torque off: the user holds the legs in the calibration pose
CAPTURE_TOLERANCE = 60  # units (~18 deg): a captured centre further off means a wrong pose


class CalibrationCommands:
    """Command handlers the controller looks up after its own; they edit ctl.cfg."""

    def __init__(self, ctl, store_path=calib_store.DEFAULT_PATH):
        self.ctl = ctl
        self.path = store_path

    def _still(self):
        """An err reply while the robot moves (calibration changes need it still), else None."""
        if self.ctl.mode in ("walk", "pose"):
            return bt_cmd.err("busy: %s; send 'stop' first" % self.ctl.mode)
        return None

    def _need_bus(self):
        return None if self.ctl.bus is not None else bt_cmd.err("no servo bus")

    def _changed(self, before):
        """Re-derive everything from the edited config; undo it if the stance is unreachable."""
        ctl = self.ctl
        ctl.kin.refresh()
        for leg in range(4):
            ctl.traj.place(leg, *ctl.home[leg])
        ctl.pose_move.current = [0.0] * 6
        bad = ctl._solve_all()
        if bad:
            ctl.cfg.apply_calibration(before)
            ctl.kin.refresh()
            ctl._solve_all()
            return bt_cmd.err("refused: the default stance would be unreachable for leg %d (%s)" % (
                bad[0], ik.REASONS[bad[1]]))
        if ctl.torque and ctl.mode != MANUAL:
            ctl.begin_standup()
        return None

    def _servo(self, sid):
        n = self.ctl.cfg.servo_index(sid)
        return n if n >= 0 else None

    def cmd_calib(self, a):
        cfg = self.ctl.cfg
        parts = ["%d:%d%s[%d-%d]" % (cfg.servo_ids[n], cfg.centres[n], "+" if cfg.directions[n] > 0 else "-",
                                     cfg.limits_min[n], cfg.limits_max[n]) for n in range(N_SERVOS)]
        return bt_cmd.ok("id:centre dir [min-max] " + " ".join(parts))

    def cmd_set(self, a):
        return self._move(a[0], None, a[1])

    def cmd_jog(self, a):
        return self._move(a[0], a[1], None)

    def _move(self, sid, delta, value):
        ctl = self.ctl
        bad = self._still()
        if bad:
            return bad
        if not ctl.torque:
            return bt_cmd.err("torque is off: send 'torque on' first")
        n = self._servo(sid)
        target = ctl.units[n] + delta if value is None else value
        lo, hi = ctl.cfg.limits_min[n], ctl.cfg.limits_max[n]
        if not lo <= target <= hi:
            return bt_cmd.err("servo %d: %d is outside its limits %d..%d" % (sid, target, lo, hi))
        ctl.motion = None
        ctl.mode = MANUAL
        ctl.units[n] = target
        return bt_cmd.ok("servo %d at %d (centre %d); 'capture' takes the pose, 'stand' leaves" % (
            sid, target, ctl.cfg.centres[n]))

    def cmd_teach(self, a):
        ctl = self.ctl
        bad = self._still() or self._need_bus()
        if bad:
            return bad
        ctl.cmd_relax(a)
        ctl.mode = TEACH
        return bt_cmd.ok("torque off: hold every leg in the calibration pose, then send capture")

    def cmd_capture(self, a):
        """Present positions of all 12 servos become their centres (the calibration pose)."""
        ctl = self.ctl
        cfg = ctl.cfg
        bad = self._still() or self._need_bus()
        if bad:
            return bad
        read = []
        for n in range(N_SERVOS):
            sid = cfg.servo_ids[n]
            code, value = ctl.bus.read_position(sid)
            if code != rx28.OK:
                return bt_cmd.err("capture: servo %d did not answer (%s); nothing changed" % (
                    sid, rx28.RESULT_NAMES[code]))
            if abs(value - cfg.centres[n]) > CAPTURE_TOLERANCE:
                return bt_cmd.err("capture: servo %d reads %d, %d units from its centre %d (max %d): "
                                  "is the leg in the calibration pose? nothing changed" % (
                                      sid, value, value - cfg.centres[n], cfg.centres[n], CAPTURE_TOLERANCE))
            read.append(value)
        before = cfg.calibration()
        new = cfg.calibration()
        for n in range(N_SERVOS):
            d = read[n] - cfg.centres[n]  # the joint range moves with the centre
            new["centres"][n] = read[n]
            new["limits_min"][n] = max(0, cfg.limits_min[n] + d)
            new["limits_max"][n] = min(rx28.POSITION_MAX, cfg.limits_max[n] + d)
        problem = cfg.apply_calibration(new)
        if problem:
            return bt_cmd.err("capture: " + problem + "; nothing changed")
        ctl.bus.torque_all(True)
        ctl.torque = True
        ctl.mode = "idle"
        bad = self._changed(before)
        if bad:
            return bad
        return bt_cmd.ok("captured " + " ".join("%d:%d" % (cfg.servo_ids[n], read[n]) for n in range(N_SERVOS))
                         + " (send save to keep)")

    def cmd_dir(self, a):
        return self._edit(a[0], "directions", a[1], None)

    def cmd_limit(self, a):
        if a[1] >= a[2]:
            return bt_cmd.err("limit: min must be below max")
        return self._edit(a[0], "limits_min", a[1], ("limits_max", a[2]))

    def _edit(self, sid, key, value, also):
        ctl = self.ctl
        bad = self._still()
        if bad:
            return bad
        n = self._servo(sid)
        before = ctl.cfg.calibration()
        new = ctl.cfg.calibration()
        new[key][n] = value
        if also:
            new[also[0]][n] = also[1]
        problem = ctl.cfg.apply_calibration(new)
        if problem:
            return bt_cmd.err(problem)
        bad = self._changed(before)
        return bad or bt_cmd.ok("servo %d %s %s (send save to keep)" % (
            sid, key.replace("_", " "), value if not also else "%d..%d" % (value, also[1])))

    def cmd_save(self, a):
        problem = calib_store.save(self.ctl.cfg, self.path)
        return bt_cmd.err("save failed: " + problem) if problem else bt_cmd.ok("saved to " + self.path)

    def cmd_revert(self, a):
        bad = self._still()
        if bad:
            return bad
        before = self.ctl.cfg.calibration()
        status, message = calib_store.load(self.ctl.cfg, self.path)
        if status != "saved":
            return bt_cmd.err("revert: %s (nothing changed)" % message)
        return self._changed(before) or bt_cmd.ok("reloaded the saved calibration")

    def cmd_factory(self, a):
        bad = self._still()
        if bad:
            return bad
        before = self.ctl.cfg.calibration()
        problem = calib_store.factory(self.ctl.cfg)
        if problem:
            return bt_cmd.err(problem)
        return self._changed(before) or bt_cmd.ok("built-in calibration (send save to keep it)")

    def cmd_scan(self, a):
        bad = self._still() or self._need_bus()
        if bad:
            return bad
        found, missing = health.scan(self.ctl.bus.ping)
        text = "found " + (" ".join("%d" % sid for sid, _ in found) or "none")
        if missing:
            text += "; missing " + " ".join("%d" % sid for sid in missing)
        return bt_cmd.ok(text)

    def cmd_health(self, a):
        mon = self.ctl.health
        if mon is None:
            return bt_cmd.err("health monitoring is off (no servo bus)")
        return bt_cmd.ok("; ".join(mon.report()))
