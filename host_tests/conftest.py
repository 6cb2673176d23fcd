"""pytest setup: firmware/ and the stub `machine`/`micropython` modules on sys.path (tools/fwload.py)."""
from hypothesis import settings

from tools import fwload

fwload.add_to_path()

settings.register_profile("repo", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("repo")
