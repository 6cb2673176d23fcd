"""The frozen-build manifest, executed the way MicroPython's manifest tool does (exec, no __file__)."""
import glob
import os

ROOT = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
BOARD = os.path.join(ROOT, "boards", "STM32F4DISC")
MANIFEST = os.path.join(BOARD, "manifest.py")


def _execute(path):
    """Run a manifest as tools/manifestfile.py does -> the set of frozen files (absolute paths).

    Only include/module/freeze/package/require exist; the working directory is the manifest's
    folder while it runs, and relative paths resolve from there."""
    frozen = set()
    includes = []

    def include(manifest, **kw):
        includes.append(manifest)

    def module(name, base_path=".", **kw):
        p = os.path.abspath(os.path.join(base_path, name))
        assert os.path.isfile(p), "module() names a missing file: %s" % p
        frozen.add(p)

    def freeze(path, script=None, **kw):
        base = os.path.abspath(path)
        assert os.path.isdir(base), "freeze() names a missing folder: %s" % base
        names = [script] if isinstance(script, str) else script
        if names is None:
            names = [os.path.relpath(p, base) for p in glob.glob(os.path.join(base, "**", "*.py"), recursive=True)]
        for n in names:
            p = os.path.join(base, n)
            assert os.path.isfile(p), "freeze() names a missing file: %s" % p
            frozen.add(p)

    def package(name, files=None, base_path=".", **kw):
        frozen.update(glob.glob(os.path.join(os.path.abspath(base_path), name, "**", "*.py"), recursive=True))

    def require(name, **kw):
        includes.append("require:" + name)

    env = {"include": include, "module": module, "freeze": freeze, "package": package, "require": require}
    with open(path) as f:
        source = f.read()
    old = os.getcwd()
    os.chdir(os.path.dirname(path))
    try:
        exec(compile(source, path, "exec"), env)
    finally:
        os.chdir(old)
    return frozen, includes


def test_manifest_needs_no_file_variable_and_freezes_the_firmware():
    frozen, includes = _execute(MANIFEST)
    want = {os.path.abspath(p) for p in glob.glob(os.path.join(ROOT, "firmware", "*.py"))
            if os.path.basename(p) != "main.py"}
    want.add(os.path.join(BOARD, "board.py"))
    assert frozen == want, "missing %s, extra %s" % (sorted(want - frozen), sorted(frozen - want))
    assert includes == ["$(PORT_DIR)/boards/manifest.py"]  # the port's defaults stay


def test_manifest_runs_from_any_working_directory(tmp_path):
    os.chdir(tmp_path)  # the tool, not the caller, sets the folder: same answer from elsewhere
    try:
        assert _execute(MANIFEST)[0]
    finally:
        os.chdir(ROOT)
