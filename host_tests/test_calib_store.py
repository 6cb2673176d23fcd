"""calib_store: round trip, atomic save and crash recovery, every bad file falls back to defaults, fuzz."""
import json
import os
import zlib

import pytest
from hypothesis import HealthCheck, given, settings, strategies as st

import calib_store as cs
from robot_config import RobotConfig
from tools import mpvm

DEFAULTS = cs.calibration(RobotConfig())
FUZZ = settings(max_examples=300, suppress_health_check=[HealthCheck.function_scoped_fixture])


def custom_cfg():
    cfg = RobotConfig()
    c = cs.calibration(cfg)
    c["centres"] = [v + 3 for v in c["centres"]]
    c["directions"][4] = -c["directions"][4]
    c["limits_min"] = [v - 1 for v in c["limits_min"]]
    assert cs.apply_calibration(cfg, c) is None
    return cfg


def valid_bytes(tmp_path):
    path = str(tmp_path / "ref.json")
    assert cs.save(custom_cfg(), path) is None
    with open(path, "rb") as f:
        return f.read()


def load_bytes(tmp_path, data, name="calib.json"):
    path = str(tmp_path / name)
    with open(path, "wb") as f:
        f.write(data)
    cfg = RobotConfig()
    return cs.load(cfg, path), cfg


def test_crc32_matches_zlib():
    for data in (b"", b"a", b"123456789", bytes(range(256))):
        assert cs.crc32(data) == zlib.crc32(data)
    assert cs.crc32("123456789") == 0xCBF43926


def test_round_trip(tmp_path):
    path = str(tmp_path / "calib.json")
    src = custom_cfg()
    assert cs.save(src, path) is None
    assert not os.path.exists(path + ".tmp")
    cfg = RobotConfig()
    status, msg = cs.load(cfg, path)
    assert status == "saved", msg
    assert cs.calibration(cfg) == cs.calibration(src) != DEFAULTS
    doc = json.loads(open(path).read())
    assert doc["format"] == cs.FORMAT_VERSION and doc["calib"] == cs.calibration(src)
    assert doc["calib"]["servo_baud"] == 57600


def test_save_replaces_existing_file(tmp_path):
    path = str(tmp_path / "calib.json")
    assert cs.save(RobotConfig(), path) is None
    assert cs.save(custom_cfg(), path) is None
    cfg = RobotConfig()
    assert cs.load(cfg, path)[0] == "saved"
    assert cs.calibration(cfg) == cs.calibration(custom_cfg())


def test_save_error_is_a_string(tmp_path):
    err = cs.save(RobotConfig(), str(tmp_path / "no_such_dir" / "calib.json"))
    assert isinstance(err, str) and err.startswith("not saved")


def test_missing(tmp_path):
    cfg = RobotConfig()
    status, msg = cs.load(cfg, str(tmp_path / "calib.json"))
    assert status == "missing" and "defaults" in msg
    assert cs.calibration(cfg) == DEFAULTS


def test_crash_between_write_and_rename_loses_nothing(tmp_path):
    path = str(tmp_path / "calib.json")
    # what save() leaves if power fails right before os.rename: a complete .tmp, no target
    with open(path + ".tmp", "w") as f:
        f.write(cs._file_text(cs.calibration(custom_cfg())))
    cfg = RobotConfig()
    status, msg = cs.load(cfg, path)
    assert status == "saved" and "recovered" in msg
    assert cs.calibration(cfg) == cs.calibration(custom_cfg())
    assert os.path.exists(path) and not os.path.exists(path + ".tmp")
    cfg2 = RobotConfig()
    assert cs.load(cfg2, path) == ("saved", "calibration loaded from %s" % path)
    assert cs.calibration(cfg2) == cs.calibration(custom_cfg())


def test_crash_during_temp_write_keeps_old_file(tmp_path):
    path = str(tmp_path / "calib.json")
    assert cs.save(custom_cfg(), path) is None
    good = cs._file_text(cs.calibration(RobotConfig()))
    with open(path + ".tmp", "w") as f:
        f.write(good[:len(good) // 2])  # the next save was cut short
    cfg = RobotConfig()
    assert cs.load(cfg, path)[0] == "saved"
    assert cs.calibration(cfg) == cs.calibration(custom_cfg())


def test_partial_tmp_without_target_is_ignored(tmp_path):
    path = str(tmp_path / "calib.json")
    good = cs._file_text(cs.calibration(custom_cfg()))
    with open(path + ".tmp", "w") as f:
        f.write(good[:-20])
    cfg = RobotConfig()
    status, msg = cs.load(cfg, path)
    assert status == "missing" and "calib.json.tmp is truncated: ignored" in msg
    assert cs.calibration(cfg) == DEFAULTS
    assert not os.path.exists(path)


def test_every_truncation_is_partial(tmp_path):
    good = valid_bytes(tmp_path)
    for k in range(len(good) - 1):
        (status, msg), cfg = load_bytes(tmp_path, good[:k])
        assert status == "partial", (k, msg)
        assert cs.calibration(cfg) == DEFAULTS
    (status, _), cfg = load_bytes(tmp_path, good[:-1])  # only the final newline lost
    assert status == "saved" and cs.calibration(cfg) == cs.calibration(custom_cfg())


def test_corrupt_files(tmp_path):
    good = valid_bytes(tmp_path)
    doc = json.loads(good)
    bad_crc = dict(doc, crc32=doc["crc32"] ^ 1)
    changed = json.loads(good)
    changed["calib"]["centres"][0] += 1  # crc no longer matches
    short = json.loads(good)
    short["calib"]["centres"] = short["calib"]["centres"][:11]
    floats = json.loads(good)
    floats["calib"]["centres"][2] = 500.0
    cases = [b"not json at all}\n", b"[1, 2, 3]\n", b"\x00\xff\xfe}\n",
             (json.dumps(bad_crc) + "\n").encode(), (json.dumps(changed) + "\n").encode(),
             (json.dumps(short) + "\n").encode(), (json.dumps(floats) + "\n").encode(),
             b'{"crc32": 1}\n', b" " * 5000 + b"}\n"]
    for data in cases:
        (status, msg), cfg = load_bytes(tmp_path, data)
        assert status in ("corrupt", "partial"), (data[:40], status, msg)
        assert cs.calibration(cfg) == DEFAULTS
    (status, _), _ = load_bytes(tmp_path, (json.dumps(bad_crc) + "\n").encode())
    assert status == "corrupt"


def test_bad_version(tmp_path):
    doc = json.loads(valid_bytes(tmp_path))
    for v in (2, 0, "1", None, True):
        (status, msg), cfg = load_bytes(tmp_path, (json.dumps(dict(doc, format=v)) + "\n").encode())
        assert status == "bad version", (v, msg)
        assert cs.calibration(cfg) == DEFAULTS


def test_out_of_range(tmp_path):
    for key, n, value in (("centres", 0, 2000), ("directions", 3, 2), ("limits_min", 5, -1),
                          ("limits_max", 7, 1024), ("limits_min", 1, 900)):
        calib = cs.calibration(RobotConfig())
        calib[key][n] = value
        payload = cs._payload_text(calib)
        text = '{"format": 1, "crc32": %d, "calib": %s}\n' % (cs.crc32(payload), payload)
        (status, msg), cfg = load_bytes(tmp_path, text.encode())
        assert status == "out of range", (key, msg)
        assert "servo" in msg
        assert cs.calibration(cfg) == DEFAULTS


def checksummed(calib):
    payload = cs._payload_text(calib)
    return ('{"format": 1, "crc32": %d, "calib": %s}\n' % (cs.crc32(payload), payload)).encode()


def stance_breaking_calib():
    """Valid values (centre inside its limits) whose limits exclude the standing femur angle."""
    calib = cs.calibration(RobotConfig())
    c = calib["centres"][1]  # right front femur: not at its centre in the default stance
    calib["limits_min"][1], calib["limits_max"][1] = c - 2, c + 2
    assert cs.apply_calibration(RobotConfig(), calib) is None
    return calib


def test_checksummed_file_that_makes_the_stance_unreachable_falls_back(tmp_path):
    cfg = custom_cfg()
    path = str(tmp_path / "calib.json")
    with open(path, "wb") as f:
        f.write(checksummed(stance_breaking_calib()))
    status, msg = cs.load(cfg, path)
    assert status == "out of range"
    assert "default stance unreachable for leg 0 (right front)" in msg
    assert cs.calibration(cfg) == cs.calibration(custom_cfg())  # untouched
    assert cs.stance_problem(cfg) is None


def test_boot_with_a_stance_breaking_file_warns_and_stands_on_the_built_in_values(tmp_path):
    from tools.sim.runner import Simulation, parse_script
    with open(str(tmp_path / "calib.json"), "wb") as f:
        f.write(checksummed(stance_breaking_calib()))
    m = Simulation(parse_script("calib\n"), flash_dir=str(tmp_path)).run()
    notices = [n for n in m["notices"] if not n.startswith("! warning: no IMU")]  # the kinematic body has none
    warnings = [n for n in notices if n.startswith("! warning:")]
    assert len(warnings) == 1 and "default stance unreachable" in warnings[0], m["notices"]
    assert notices[1:4] == ["! servos at 57600 baud (12 answer)", "! torque on, standing up",
                            "! standing"]
    calib = next(r for r in m["replies"] if r.startswith("ok id:centre"))
    assert " 2:393-[" in calib  # servo 2 (right front femur): built-in centre and limits


def test_failed_save_removes_its_temp_file_and_keeps_the_old_one(tmp_path, monkeypatch):
    path = str(tmp_path / "calib.json")
    assert cs.save(RobotConfig(), path) is None
    before = open(path, "rb").read()

    def fail(*a):
        raise OSError(28, "No space left on device")

    for name in ("rename", "fsync"):
        with monkeypatch.context() as m:
            m.setattr(cs.os, name, fail)
            err = cs.save(custom_cfg(), path)
        assert err.startswith("not saved: ") and "28" in err, err
        assert sorted(os.listdir(str(tmp_path))) == ["calib.json"]
        assert open(path, "rb").read() == before


def test_a_stray_temp_directory_is_reported_as_what_it_is(tmp_path):
    path = str(tmp_path / "calib.json")
    os.mkdir(path + ".tmp")
    cfg = RobotConfig()
    status, msg = cs.load(cfg, path)
    assert status == "missing"
    assert msg.endswith("(%s.tmp is a directory, not a file: ignored)" % path), msg
    err = cs.save(custom_cfg(), path)
    assert err == "not saved: %s.tmp is a directory; remove it" % path
    assert os.path.isdir(path + ".tmp") and not os.path.exists(path)
    os.rmdir(path + ".tmp")
    os.mkdir(path)
    status, msg = cs.load(cfg, path)
    assert status == "corrupt" and msg == "%s is a directory, not a file" % path + cs.REDO
    assert cs.calibration(cfg) == DEFAULTS


def test_format_takes_the_optional_servo_baud(tmp_path):
    """servo_baud, appended to FIELDS, is written and checked when present; files written
    before it (without it) stay valid."""
    calib = cs.calibration(RobotConfig())
    text = cs._file_text(calib)
    assert text.endswith(', "limits_max": %s, "servo_baud": 57600, "servo_delay_us": 500, "battery_dv": 140}}\n'
                         % ("[" + ", ".join(str(v) for v in calib["limits_max"]) + "]"))
    assert cs._check_calib(calib) is None
    old_calib = dict(calib)
    for field in ("servo_baud", "servo_delay_us", "battery_dv"):
        del old_calib[field]
    old = cs._file_text(old_calib)
    assert '"servo_baud"' not in old and cs._check_calib(old_calib) is None
    calib["servo_baud"] = 1.5
    assert cs._check_calib(calib) == "servo_baud must be whole numbers"
    path = str(tmp_path / "calib.json")
    with open(path, "w") as f:
        f.write(old)
    assert cs.load(RobotConfig(), path)[0] == "saved"


def test_failed_load_leaves_modified_cfg_untouched(tmp_path):
    cfg = custom_cfg()
    load_bytes(tmp_path, b"garbage")
    path = str(tmp_path / "calib.json")
    assert cs.load(cfg, path)[0] == "partial"
    assert cs.calibration(cfg) == cs.calibration(custom_cfg())


def test_factory(tmp_path):
    cfg = custom_cfg()
    assert cs.factory(cfg) is None
    assert cs.calibration(cfg) == DEFAULTS


@FUZZ
@given(st.binary(max_size=600))
def test_fuzz_random_bytes(tmp_path, data):
    (status, msg), cfg = load_bytes(tmp_path, data)
    assert status in ("corrupt", "partial", "bad version", "out of range"), (status, msg)
    assert isinstance(msg, str)
    assert cs.calibration(cfg) == DEFAULTS


@FUZZ
@given(st.data())
def test_fuzz_flipped_and_truncated(tmp_path, data):
    good = bytearray(valid_bytes(tmp_path))
    for _ in range(data.draw(st.integers(1, 3))):
        i = data.draw(st.integers(0, len(good) - 1))
        good[i] = data.draw(st.integers(0, 255))
    if data.draw(st.booleans()):
        good = good[:data.draw(st.integers(0, len(good)))]
    (status, msg), cfg = load_bytes(tmp_path, bytes(good))
    assert isinstance(msg, str)
    # never applies anything but exactly what was saved
    if status == "saved":
        assert cs.calibration(cfg) == cs.calibration(custom_cfg())
    else:
        assert status in ("corrupt", "partial", "bad version", "out of range"), status
        assert cs.calibration(cfg) == DEFAULTS


@FUZZ
@given(st.binary(max_size=400), st.booleans())
def test_fuzz_tmp_recovery(tmp_path, data, with_good_tmp):
    path = str(tmp_path / "calib.json")
    for p in (path, path + ".tmp"):
        if os.path.exists(p):
            os.remove(p)
    with open(path + ".tmp", "wb") as f:
        f.write(cs._file_text(cs.calibration(custom_cfg())).encode() if with_good_tmp else data)
    cfg = RobotConfig()
    status, msg = cs.load(cfg, path)
    if with_good_tmp:
        assert status == "saved" and cs.calibration(cfg) == cs.calibration(custom_cfg())
    else:
        assert status == "missing", msg
        assert cs.calibration(cfg) == DEFAULTS


def test_under_micropython():
    if not mpvm.available():
        pytest.fail(mpvm.SETUP_HINT)
    res = mpvm.run_json(
        "import json, os, calib_store as cs\n"
        "from robot_config import RobotConfig\n"
        "P = '/tmp_calib.json'\n"
        "cfg = RobotConfig(); cfg.centres[0] += 3\n"
        "out = {'missing': cs.load(RobotConfig(), P)[0], 'save': cs.save(cfg, P)}\n"
        "out['save2'] = cs.save(cfg, P)\n"  # rename over an existing file
        "c2 = RobotConfig(); out['load'] = cs.load(c2, P)[0]; out['c0'] = c2.centres[0]\n"
        "text = open(P).read()\n"
        "out['crc_ok'] = json.loads(text)['crc32']\n"
        "f = open(P, 'w'); f.write(text[:100]); f.close()\n"
        "out['partial'] = cs.load(RobotConfig(), P)[0]\n"
        "f = open(P, 'wb'); f.write(bytes([0xff, 0xfe, 0x7b]) + b'}\\n'); f.close()\n"
        "out['binary'] = cs.load(RobotConfig(), P)[0]\n"
        "os.remove(P)\n"
        "f = open(P + '.tmp', 'w'); f.write(text); f.close()\n"
        "c3 = RobotConfig(); out['recover'] = cs.load(c3, P)[0]; out['c3'] = c3.centres[0]\n"
        "out['files'] = sorted(n for n in os.listdir('/') if n.startswith('tmp_calib'))\n"
        "out['factory'] = cs.factory(c3); out['c3f'] = c3.centres[0]\n"
        "print(json.dumps(out))\n")
    default0 = RobotConfig().centres[0]
    assert res["missing"] == "missing" and res["save"] is None and res["save2"] is None
    assert res["load"] == "saved" and res["c0"] == default0 + 3
    cfg = RobotConfig()
    cfg.centres[0] += 3
    assert res["crc_ok"] == zlib.crc32(cs._payload_text(cs.calibration(cfg)).encode())
    assert res["partial"] == "partial" and res["binary"] == "corrupt"
    assert res["recover"] == "saved" and res["c3"] == default0 + 3
    assert res["files"] == ["tmp_calib.json"]
    assert res["factory"] is None and res["c3f"] == default0


def _file_with(calib):
    payload = cs._payload_text(calib)
    return ('{"format": 1, "crc32": %d, "calib": %s}\n' % (cs.crc32(payload), payload)).encode()


def test_servo_baud_is_saved_and_loaded_as_the_rate_to_try_first(tmp_path):
    path = str(tmp_path / "calib.json")
    src = custom_cfg()
    src.servo_baud = 1000000
    assert cs.save(src, path) is None
    cfg = RobotConfig()
    assert cs.load(cfg, path)[0] == "saved"
    # the boot search sets the live rate; revert/load never switches the bus by itself
    assert cfg.saved_baud == 1000000 and cfg.servo_baud == 57600


def test_a_file_without_servo_baud_still_loads_and_boot_looks_at_the_current_rate(tmp_path):
    calib = cs.calibration(custom_cfg())
    del calib["servo_baud"]
    (status, _), cfg = load_bytes(tmp_path, _file_with(calib))
    assert status == "saved" and cfg.saved_baud == cfg.servo_baud == 57600
    assert cs.calibration(cfg) == cs.calibration(custom_cfg())


@pytest.mark.parametrize("bps,status", [(9600, "out of range"), (115200, "out of range"),
                                        (-1, "out of range"), ("57600", "corrupt"),
                                        (True, "corrupt"), (57600.0, "corrupt")])
def test_a_servo_baud_we_cannot_run_is_refused_and_changes_nothing(tmp_path, bps, status):
    text = cs._payload_text(cs.calibration(custom_cfg()))
    payload = text[:text.index(', "servo_baud"')] + ', "servo_baud": %s}' % json.dumps(bps)
    data = ('{"format": 1, "crc32": %d, "calib": %s}\n' % (cs.crc32(payload), payload)).encode()
    (got, msg), cfg = load_bytes(tmp_path, data)
    assert got == status and "servo_baud" in msg
    assert cs.calibration(cfg) == DEFAULTS and cfg.servo_baud == 57600
    assert cfg.saved_baud is None
