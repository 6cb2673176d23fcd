"""pytest setup: firmware/ and the stub `machine`/`micropython` modules on sys.path (tools/fwload.py)."""
import pytest
from hypothesis import settings

from tools import fwload

fwload.add_to_path()

settings.register_profile("repo", derandomize=True, deadline=None, print_blob=True)
settings.load_profile("repo")


@pytest.fixture
def bus_clock(monkeypatch):
    """rx28_bus.Bus waits for replies on a clock of its own (1 us per look), not on a busy machine's."""
    import rx28_bus
    t = [0]

    def ticks_us():
        t[0] += 1
        return t[0]

    monkeypatch.setattr(rx28_bus, "ticks_us", ticks_us)
