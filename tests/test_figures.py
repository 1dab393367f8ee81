"""Figures of many robots: a colour map and a colour bar instead of a legend entry each;
a figure set of a 30-robot run written whole."""
import os

from conftest import SCENARIOS

import zswarm
from zswarm.views import figures
from zswarm.views.mpl import plt


def test_up_to_ten_robots_get_the_cycle_and_more_a_colour_map():
    few, scale = figures.robot_colours(plt, [1, 2, 3])
    assert scale is None and len(set(few)) == 3
    ids = list(range(1, 31))
    many, scale = figures.robot_colours(plt, ids)
    assert scale is not None and len(set(many)) == 30
    assert (scale.norm.vmin, scale.norm.vmax) == (1, 30)
    assert many[0] == scale.to_rgba(1) and many[-1] == scale.to_rgba(30)
    fig, ax = plt.subplots()
    figures.colour_bar(fig, ax, scale)
    assert [a.get_ylabel() for a in fig.axes[1:]] == ["robot id"]
    figures.colour_bar(fig, ax, None)
    assert len(fig.axes) == 2
    plt.close(fig)


def test_a_thirty_robot_run_gets_its_figures(tmp_path):
    run = zswarm.run(os.path.join(SCENARIOS, "swarm_30.toml"), tmp_path / "r", in_process=True,
                     overrides=["max_time_s=1"])
    out = figures.write_figures(run.path, ("png",))
    assert {"trajectories.png", "speed.png", "formation_error.png"} <= set(out["figures"])
    for name in out["figures"]:
        assert os.path.getsize(os.path.join(run.path, "figures", name)) > 10_000, name
