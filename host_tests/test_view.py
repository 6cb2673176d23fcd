"""--view: MuJoCo's viewer on the twin under Xvfb (screenshots not blank, the path drawn, real time); a clear message without a display."""
import os
import re
import select
import shutil
import subprocess
import sys
import time

import numpy as np
import pytest

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
SIM = [sys.executable, "-m", "tools.sim", "--physics", "mujoco"]


def test_view_without_a_display_says_what_to_do():
    env = {k: v for k, v in os.environ.items() if k not in ("DISPLAY", "WAYLAND_DISPLAY")}
    got = subprocess.run(SIM + ["--view", "--commands", "-"], cwd=ROOT, input="", env=env,
                         capture_output=True, text=True, timeout=60)
    assert got.returncode == 2
    assert "Traceback" not in got.stderr and len(got.stderr.strip().splitlines()) == 1
    assert "--view needs a window: no display" in got.stderr and "xvfb-run" in got.stderr


def test_view_needs_the_twin():
    got = subprocess.run([sys.executable, "-m", "tools.sim", "--view", "--commands", "-"], cwd=ROOT,
                         input="", capture_output=True, text=True, timeout=60)
    assert got.returncode == 2 and "--view needs --physics mujoco" in got.stderr


@pytest.fixture
def xvfb():
    """A virtual X display (Debian's xvfb, installed by `make setup` when run as root)."""
    if shutil.which("Xvfb") is None:
        pytest.skip("Xvfb is not installed (make setup installs Debian's xvfb when run as root "
                    "with apt-get)")
    r, w = os.pipe()
    proc = subprocess.Popen(["Xvfb", "-displayfd", str(w), "-screen", "0", "640x480x24",
                             "-nolisten", "tcp"], pass_fds=(w,), stderr=subprocess.DEVNULL)
    os.close(w)
    number = b""
    try:
        while not number.endswith(b"\n"):
            ready, _, _ = select.select([r], [], [], 30)
            chunk = os.read(r, 16) if ready else b""
            if not chunk:
                pytest.fail("Xvfb did not start")
            number += chunk
        yield ":" + number.decode().strip()
    finally:
        os.close(r)
        proc.kill()
        proc.wait()


def _grab(display):
    from PIL import ImageGrab
    return np.asarray(ImageGrab.grab(xdisplay=display).convert("RGB"))


def _not_blank(img):
    return img.std() > 10 and len(np.unique(img.reshape(-1, 3), axis=0)) > 50


def _path_pixels(img):
    """Pixels of the body path's colour (orange, PATH_RGBA in tools/sim/view.py)."""
    r, g, b = (img[..., i].astype(int) for i in range(3))
    return int(np.count_nonzero((r > 170) & (g > 40) & (g < 140) & (b < 80)))


def test_view_under_xvfb(xvfb, tmp_path):
    script = tmp_path / "walk.txt"
    script.write_text("walk 2.5 0 0 3 30 2\n@wait done\n")
    # Mesa's software renderer on one thread: the viewer redraws as fast as it can, and on a
    # shared machine one core for it is plenty
    env = dict(os.environ, DISPLAY=xvfb, LP_NUM_THREADS="1")
    env.pop("WAYLAND_DISPLAY", None)
    t0 = time.monotonic()
    proc = subprocess.Popen(SIM + ["--view", "--commands", str(script), "--seconds", "8"], cwd=ROOT,
                            env=env, stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True)
    shots = []
    try:
        first = proc.stdout.readline()
        assert first.startswith("view: MuJoCo viewer open"), first + proc.stderr.read()
        while proc.poll() is None:
            img = _grab(xvfb)
            if _not_blank(img):
                shots.append(img)
            time.sleep(0.3)
        out, err = proc.communicate(timeout=60)
    finally:
        proc.kill()
    wall = time.monotonic() - t0
    assert proc.returncode == 0, err
    assert shots, "every screenshot of the viewer was blank"
    from PIL import Image
    Image.fromarray(shots[-1]).save(tmp_path / "view.png")
    assert max(_path_pixels(s) for s in shots) > 20  # the walked path is drawn on the floor
    sim_s = float(re.search(r"sim (\d+\.\d) s:", out).group(1))
    assert re.search(r"\b2 cycles\b", out), out
    assert wall >= sim_s  # real time: never faster than the wall clock
