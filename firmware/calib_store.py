"""Calibration file on flash: versioned, CRC-32 checked, written atomically, never crashes on load."""
import json
import os

from robot_config import RobotConfig, N_SERVOS

DEFAULT_PATH = "calib.json"  # relative: the board runs main.py in /flash
FORMAT_VERSION = 1
MAX_FILE_BYTES = 2048  # a valid file is about 400 bytes; anything bigger is not ours
KEYS = ("centres", "directions", "limits_min", "limits_max")

# load() statuses
SAVED = "saved"  # the file was valid and its calibration is now in cfg
MISSING = "missing"  # no file: cfg untouched (built-in defaults at boot)
CORRUPT = "corrupt"  # unreadable, not our JSON, wrong structure or checksum mismatch
PARTIAL = "partial"  # truncated (power cut while writing)
BAD_VERSION = "bad version"  # written by another firmware's format
OUT_OF_RANGE = "out of range"  # checksum fine but RobotConfig.apply_calibration refused it

# File layout (ASCII, one line, keys in this order, newline at the end):
#   {"format": 1, "crc32": 1234567890, "calib": {"centres": [..12..], "directions": [...],
#    "limits_min": [...], "limits_max": [...]}}
# crc32 is CRC-32 (IEEE, as zlib.crc32) of _payload_text(calib), the canonical text of the
# "calib" object, which is exactly what save() writes for it. Every complete file ends with "}\n":
# JSON that does not parse and lacks that ending was cut short ("partial"), otherwise "corrupt".


def crc32(data, crc=0):
    """CRC-32 (IEEE 802.3, same values as zlib.crc32) of a str or bytes-like, pure Python."""
    crc = ~crc & 0xFFFFFFFF
    for b in data:
        if isinstance(b, str):
            b = ord(b)
        crc ^= b
        for _ in range(8):
            crc = (crc >> 1) ^ 0xEDB88320 if crc & 1 else crc >> 1
    return ~crc & 0xFFFFFFFF


def _ints_text(vals):
    return "[" + ", ".join([str(v) for v in vals]) + "]"


def _payload_text(calib):
    return "{" + ", ".join(['"%s": %s' % (k, _ints_text(calib[k])) for k in KEYS]) + "}"


def _file_text(calib):
    payload = _payload_text(calib)
    return '{"format": %d, "crc32": %d, "calib": %s}\n' % (FORMAT_VERSION, crc32(payload), payload)


def _exists(path):
    try:
        os.stat(path)
        return True
    except OSError:
        return False


def _remove(path):
    try:
        os.remove(path)
    except OSError:
        pass


def _int(v):
    return isinstance(v, int) and not isinstance(v, bool)


def _check_calib(calib):
    """None when calib has the four lists of 12 whole numbers, else what is wrong."""
    if not isinstance(calib, dict):
        return "no calibration object"
    for k in KEYS:
        vals = calib.get(k)
        if not isinstance(vals, list) or len(vals) != N_SERVOS:
            return "%s must list %d values" % (k, N_SERVOS)
        for v in vals:
            if not _int(v):
                return "%s must be whole numbers" % k
    return None


def _parse(path):
    """Read and check a calibration file -> (status, message, calib or None). Never raises."""
    try:
        f = open(path, "rb")
    except OSError:
        return MISSING, "no calibration file %s" % path, None
    try:
        try:
            raw = f.read(MAX_FILE_BYTES + 1)
        finally:
            f.close()
    except Exception as e:  # noqa: BLE001 - a flash read error must not stop the boot
        return CORRUPT, "cannot read %s: %r" % (path, e), None
    if not raw:
        return PARTIAL, "%s is empty" % path, None
    if len(raw) > MAX_FILE_BYTES:
        return CORRUPT, "%s is too large" % path, None
    for b in raw:  # save() writes plain ASCII; MicroPython's decode() would not check UTF-8
        if b > 126 or (b < 32 and b not in (9, 10, 13)):
            return CORRUPT, "%s holds non-text bytes" % path, None
    text = raw.decode()
    try:
        doc = json.loads(text)
    except Exception:  # noqa: BLE001 - ValueError, RecursionError, MemoryError...
        doc = None
        if not text.endswith("}\n"):
            return PARTIAL, "%s is truncated" % path, None
    if not isinstance(doc, dict):
        return CORRUPT, "%s is not a calibration file" % path, None
    if "format" not in doc:
        return CORRUPT, "%s has no format version" % path, None
    ver = doc.get("format")
    if not _int(ver) or ver != FORMAT_VERSION:
        return BAD_VERSION, "%s has format %r, expected %d" % (path, ver, FORMAT_VERSION), None
    calib = doc.get("calib")
    why = _check_calib(calib)
    if why:
        return CORRUPT, "%s: %s" % (path, why), None
    crc = doc.get("crc32")
    if not _int(crc) or crc != crc32(_payload_text(calib)):
        return CORRUPT, "%s: checksum mismatch" % path, None
    probe = RobotConfig()  # range check without touching the caller's cfg
    try:
        why = probe.apply_calibration(calib)
    except Exception as e:  # noqa: BLE001
        why = repr(e)
    if why:
        return OUT_OF_RANGE, "%s: %s" % (path, why), None
    return SAVED, "calibration loaded from %s" % path, calib


def _apply(cfg, calib, message):
    try:
        why = cfg.apply_calibration(calib)
    except Exception as e:  # noqa: BLE001
        why = repr(e)
    if why:
        return OUT_OF_RANGE, "%s (not applied: %s)" % (message, why)
    return SAVED, message


def load(cfg, path=DEFAULT_PATH):
    """Apply the stored calibration to cfg -> (status, message); cfg is untouched unless "saved".

    status: "saved", "missing", "corrupt", "partial", "bad version" or "out of range"; message is
    one line for the user. With the file missing but a complete, valid path + ".tmp" left by a
    save() cut between its write and its rename, the .tmp is renamed into place and applied.
    """
    try:
        if _exists(path):
            status, message, calib = _parse(path)
            if status != SAVED:
                return status, message
            return _apply(cfg, calib, message)
        tmp = path + ".tmp"
        if not _exists(tmp):
            return MISSING, "no calibration file %s: defaults kept" % path
        status, message, calib = _parse(tmp)
        if status != SAVED:
            return MISSING, "no calibration file %s: defaults kept (ignored %s: %s)" % (
                path, tmp, status)
        try:
            os.rename(tmp, path)
            message = "calibration recovered from %s" % tmp
        except OSError as e:
            message = "calibration used from %s (rename failed: %r)" % (tmp, e)
        return _apply(cfg, calib, message)
    except Exception as e:  # noqa: BLE001 - last resort: the boot must go on
        return CORRUPT, "calibration load failed: %r" % e


def save(cfg, path=DEFAULT_PATH):
    """Write cfg's calibration to path atomically (path.tmp, read back, rename) -> None or error."""
    try:
        calib = cfg.calibration()
        why = _check_calib(calib)
        if why:
            return "not saved: %s" % why
        text = _file_text(calib)
        tmp = path + ".tmp"
        f = open(tmp, "w")
        try:
            n = f.write(text)
            f.flush()
            if hasattr(os, "fsync") and hasattr(f, "fileno"):  # CPython
                os.fsync(f.fileno())
        finally:
            f.close()
        if n is not None and n != len(text):
            _remove(tmp)
            return "not saved: short write to %s (%d of %d bytes)" % (tmp, n, len(text))
        status, message, back = _parse(tmp)
        if status != SAVED or back != calib:
            _remove(tmp)
            return "not saved: read-back of %s failed (%s)" % (tmp, message)
        os.rename(tmp, path)  # replaces path (POSIX; MicroPython FAT/littlefs)
        if hasattr(os, "sync") and not hasattr(os, "fsync"):  # MicroPython: flush the block device
            os.sync()
        return None
    except Exception as e:  # noqa: BLE001 - OSError (flash full, no such dir), MemoryError
        return "not saved: %r" % e


def factory(cfg):
    """Put the built-in calibration (RobotConfig() values) back into cfg -> None or error string.

    The file is not touched: call save(cfg, path) afterwards to make it stick across reboots."""
    try:
        return cfg.apply_calibration(RobotConfig().calibration())
    except Exception as e:  # noqa: BLE001
        return "factory reset failed: %r" % e
