# Freezes the firmware into a custom MicroPython build for the STM32F4 Discovery (see README).
# Relative paths are resolved from this file's folder. main.py stays on the flash filesystem.
import os

include("$(PORT_DIR)/boards/manifest.py")
module("board.py")
_FW = "../../firmware"
freeze(_FW, tuple(sorted(f for f in os.listdir(os.path.join(os.path.dirname(__file__), _FW))
                         if f.endswith(".py") and f != "main.py")))
