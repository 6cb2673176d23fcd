"""tools/flash.py's frozen build: flash a MicroPython image (dfu-util or st-flash), then the files it still needs.

The frozen build carries every firmware module (and the pin map) in flash; on the board's filesystem it
needs only main.py, plus board.py when the image was built without it. A module file left on the
filesystem from an earlier .mpy/.py deployment would be imported instead of the frozen one (the
filesystem comes first on sys.path), so those are removed."""
import ast
from pathlib import Path

from tools.flash_plan import SOURCE_ONLY

FLASH_BASE = 0x08000000   # STM32F4 internal flash
FLASH_TEXT = 0x08020000   # the stm32 port's firmware1.bin (text) goes here, firmware0.bin at the base
DFU_ID = "0483:df11"      # the STM32 system bootloader in DFU mode
NOTES = {
    "dfu-util": "DFU: micro-USB CN5 to the PC, a jumper from BOOT0 to VDD (header P2), press RESET; after\n"
                "flashing remove the jumper and press RESET (the tool waits for MicroPython to come up).",
    "st-flash": "ST-LINK: mini-USB CN1 to the PC (and micro-USB CN5 for MicroPython's REPL); st-flash resets the board.",
}
INSTALL = {"dfu-util": "apt-get install dfu-util", "st-flash": "apt-get install stlink-tools"}
# Asks which modules the board has frozen: a fresh import (a module main.py already imported is set
# aside, so `mpremote resume` cannot fool it) with only the frozen path searched (MicroPython 1.20+).
PROBE = ("board", "robot_config")
FROZEN_QUERY = """\
import sys
p = list(sys.path)
if '.frozen' in p:
    sys.path.clear()
    sys.path.append('.frozen')
r = []
for n in %r:
    m = sys.modules.pop(n, None)
    try:
        __import__(n)
        r.append(n)
    except ImportError:
        pass
    sys.modules.pop(n, None)
    if m is not None:
        sys.modules[n] = m
sys.path.clear()
sys.path.extend(p)
print(r)
""" % (PROBE,)


def _flash_cmds(tool, path, exe):
    """The command lines that write image `path` with `tool` (found at exe)."""
    if tool == "dfu-util":
        if path.suffix == ".dfu":
            return [[exe, "-a", "0", "-d", DFU_ID, "-D", str(path)]]
        return [[exe, "-a", "0", "-d", DFU_ID, "-s", f"{FLASH_BASE:#x}:leave", "-D", str(path)]]
    if path.suffix == ".hex":
        return [[exe, "--reset", "--format", "ihex", "write", str(path)]]
    second = path.with_name(path.name.replace("0.bin", "1.bin"))
    if path.name.endswith("0.bin") and second.is_file():  # the stm32 port's two-part image
        return [[exe, "write", str(path), f"{FLASH_BASE:#x}"], [exe, "--reset", "write", str(second), f"{FLASH_TEXT:#x}"]]
    return [[exe, "--reset", "write", str(path), f"{FLASH_BASE:#x}"]]


def flash_plan(image, which):
    """(tool, [command lines]) that flash `image` (a .dfu/.hex/.bin file or the build folder holding them)
    with whichever of dfu-util and st-flash is installed (which(name) -> path or None); ValueError if none fits."""
    image = Path(image)
    folder = image if image.is_dir() else image.parent
    if image.is_dir():
        candidates = [folder / "firmware.dfu", folder / "firmware.hex", folder / "firmware0.bin"]
    elif image.is_file():
        candidates = [image] + [image.with_suffix(s) for s in (".dfu", ".hex") if image.with_suffix(s) != image]
    else:
        raise ValueError(f"no firmware image at {image}")
    candidates = [c for c in candidates if c.is_file() and c.suffix in (".dfu", ".hex", ".bin")]
    if not candidates:
        raise ValueError(f"{image}: not a .dfu, .hex or .bin image (nor a build folder holding firmware.dfu/.hex)")
    needs = []
    for c in candidates:
        for tool in ("dfu-util",) if c.suffix == ".dfu" else ("st-flash", "dfu-util") if c.suffix == ".bin" else ("st-flash",):
            exe = which(tool)
            if exe:
                return tool, _flash_cmds(tool, c, exe)
            needs.append(f"{c.name} needs {tool} ({INSTALL[tool]})")
    raise ValueError("cannot flash the image: neither dfu-util nor st-flash is installed for it:\n  "
                     + "\n  ".join(dict.fromkeys(needs)))


def parse_frozen(text):
    """The FROZEN_QUERY answer -> the set of probed modules the board has frozen."""
    line = next((ln for ln in reversed((text or "").splitlines()) if ln.startswith("[")), "[]")
    return set(ast.literal_eval(line))


def stale_files(board_files, module_names):
    """Files on the board's filesystem that would shadow a frozen module: NAME.py/NAME.mpy for each module."""
    return sorted(n for n in board_files if n not in SOURCE_ONLY and n.rsplit(".", 1)[0] in module_names
                  and n.rsplit(".", 1)[-1] in ("py", "mpy"))
