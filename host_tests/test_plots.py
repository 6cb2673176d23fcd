"""The run's plots show what they say: footprints in paths.png, the commands a real-time client
sent in the Commands panel; the bench plots' titles say what is plotted."""
import socket
import time

import pytest

from test_links import standing_on_tcp
from tools.sim import plots
from tools.sim.runner import Simulation, parse_script
from tools.sim.transcript import Transcript


def footprints(sim):
    return sum(1 for s in sim.samples for f in s["feet_m"] if f[2] < plots.FOOT_DOWN_M)


@pytest.mark.parametrize("physics", ["none", "mujoco"])
def test_paths_has_footprints(physics):
    sim = Simulation(parse_script("walk 2.5 0 0 3 30 2\n@wait done\n"), physics=physics)
    sim.run()
    # most samples have three or four feet on the floor (the dualpod lifts two at a time)
    assert footprints(sim) > 2 * len(sim.samples)


def test_the_client_commands_are_listed():
    sim, link, runner = standing_on_tcp(30)
    with socket.create_connection(("127.0.0.1", link.port), timeout=10) as s:
        s.sendall(b"status\r\n")
        time.sleep(0.3)
        for _ in range(10):  # a held key, as the RC apps repeat it
            s.sendall(b"F")
            time.sleep(0.05)
        s.sendall(b"S")
        time.sleep(0.5)
        s.sendall(b"walk 2.5 0 0 3 30 1\r\n")
        time.sleep(0.5)
    runner.join(30)
    assert not runner.is_alive()
    assert [c for _, c in sim.commands] == ["status", "F", "S", "walk 2.5 0 0 3 30 1"]
    assert [label for _, _, label in plots._commands(sim)] == [
        "status", "key F", "key S", "walk 2.5 0 0 3 30 1"]


def test_transcript_lines_keys_and_noise():
    out = []
    t = Transcript(out)
    t.feed(0, b"FFF")
    t.feed(80, b"F")
    t.feed(2000, b"F")   # a new press
    t.feed(2100, b"walk 1 0 0")
    t.poll(2300)
    t.poll(2400)         # ended by the pause
    t.feed(3000, b"\xff\x01\r\n")
    t.feed(3100, b"stop\r\nstatus\n")
    assert [x for _, x in out] == ["F", "F", "walk 1 0 0", "(non-text bytes)", "stop", "status"]


class _Any(dict):
    def __missing__(self, key):
        return 0.5


class _Results(dict):
    """Stand-in bench results: every measurement 0.5, the leg rows of table 4.1."""

    def __missing__(self, key):
        if key[0] == "leg":
            return {"rows": [{"set_cm": k, "actual_cm": k, "world_cm": 1.0} for k in range(1, 6)]}
        return _Any()


def test_bench_plots_say_what_is_plotted(tmp_path, monkeypatch):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    from tools.bench import plots as bench_plots
    figures, close = {}, plt.close

    def keep(fig):
        texts = [a.get_title() for a in fig.axes] + [fig._suptitle.get_text() if fig._suptitle else ""]
        legends = [a.get_legend() for a in fig.axes if a.get_legend() is not None]
        labels = [t.get_text() for a in fig.axes for t in a.texts]
        figures[len(figures)] = (texts, legends, labels, fig)
        close(fig)

    monkeypatch.setattr(plt, "close", keep)
    bench_plots.plots(_Results(), str(tmp_path))
    titles = [" ".join(t for t in f[0] if t) for f in figures.values()]
    assert len(titles) == 6
    for t in titles:  # what is plotted first, the thesis table after it
        assert not t.startswith("Table") and "thesis table" in t, t
    heading = next(f for f in figures.values() if "Heading" in " ".join(f[0]))
    legend, fig = heading[1][0], heading[3]
    fig.canvas.draw()
    box, axes = legend.get_window_extent(), fig.axes[0].get_window_extent()
    assert box.x0 >= axes.x1  # beside the plot, not over the data
    assert legend.get_texts()[0].get_fontsize() >= 8
    leg = next(f for f in figures.values() if "One leg" in " ".join(f[0]))
    assert any("over the floor" in t for t in leg[2])  # the ~1 cm line is explained on the plot
