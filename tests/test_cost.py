"""`shadeline cost`'s arithmetic without timing anything: a fake clock and a fake render give
scripted durations, and the medians, spreads, verdicts and the interleaving are checked
exactly."""
import re
from types import SimpleNamespace

import numpy as np
import pytest

from renderer import cost
from renderer.effects import scene_effects
from renderer.scene_file import parse_scene

SCENE = """
[render]
width = 8
height = 6
[ambient]
intensity = 0.2
[materials.m]
emission = [0.1, 0.0, 0.0]
[[lights]]
type = "directional"
direction = [0, -1, -1]
[[objects]]
primitive = "icosphere"
subdivisions = 1
material = "m"
"""


def test_summarize_is_the_median_and_the_range():
    assert cost.summarize([0.3, 0.1, 0.2]) == {"median": 0.2, "min": 0.1, "max": 0.3}
    assert cost.summarize([0.4, 0.1, 0.2, 0.3]) == {"median": 0.25, "min": 0.1, "max": 0.4}


@pytest.mark.parametrize("with_times, without_times, expected", [
    ([0.10, 0.11, 0.12], [0.05, 0.06, 0.07], cost.COSTS),          # ranges apart
    ([0.10, 0.11, 0.12], [0.09, 0.10, 0.13], cost.WITHIN_NOISE),   # overlap
    ([0.10, 0.11, 0.12], [0.07, 0.08, 0.10], cost.WITHIN_NOISE),   # touch: not apart
    ([0.10, 0.11, 0.12], [0.13, 0.14, 0.20], cost.FASTER_WITH_IT),
    ([0.10], [0.05], cost.ONE_RUN),
    ([0.10, 0.11], [0.05], cost.ONE_RUN),
])
def test_verdict(with_times, without_times, expected):
    assert cost.verdict(with_times, without_times) == expected


class FakeRenderer:
    """Renders nothing: each configuration (named by the effect it lacks) takes the scripted
    durations in turn, on a fake clock; the first, untimed render of each takes none."""

    def __init__(self, scene, durations):
        self.all = set(scene_effects(scene))
        self.durations = {k: list(v) for k, v in durations.items()}
        self.now, self.calls, self.seen = 0.0, [], set()

    def clock(self):
        return self.now

    def render(self, config):
        missing = self.all - set(scene_effects(config))
        name = missing.pop() if missing else "(all)"
        self.calls.append(name)
        if name in self.seen:
            self.now += self.durations[name].pop(0)
        self.seen.add(name)
        rgba = np.zeros((2, 2, 4))
        rgba[0, 0, 0] = 0.0 if name == "emission" else 0.1
        return SimpleNamespace(rgba=rgba, stats={"variant": f"v-{name}"})


def test_measure_interleaves_and_reports_medians_spreads_and_verdicts():
    scene = parse_scene(SCENE)
    fake = FakeRenderer(scene, {
        "(all)": [0.100, 0.104, 0.102],
        "ambient": [0.099, 0.101, 0.103],      # within noise (a warm run differs by more)
        "diffuse": [0.050, 0.052, 0.051],      # a real cost: 0.102 - 0.051
        "emission": [0.120, 0.125, 0.121],     # slower without it: not a negative cost
    })
    rows = cost.measure(scene, repeat=3, render=fake.render, clock=fake.clock)
    # Untimed once each, then rounds that each start one configuration further on.
    order = ["(all)", "ambient", "diffuse", "emission"]
    assert fake.calls == order + order + order[1:] + order[:1] + order[2:] + order[:2]
    by = {r["effect"]: r for r in rows}
    assert [r["effect"] for r in rows] == order
    assert by["(all)"]["seconds"] == pytest.approx(0.102)
    assert by["(all)"]["spread"] == pytest.approx((0.100, 0.104))
    assert by["ambient"]["verdict"] == cost.WITHIN_NOISE
    assert by["ambient"]["cost_seconds"] is None and by["ambient"]["cost_fraction"] is None
    assert by["ambient"]["difference_seconds"] == pytest.approx(0.001)
    assert by["diffuse"]["verdict"] == cost.COSTS
    assert by["diffuse"]["cost_seconds"] == pytest.approx(0.051)
    assert by["diffuse"]["cost_fraction"] == pytest.approx(0.5)
    assert by["diffuse"]["spread"] == pytest.approx((0.050, 0.052))
    assert by["emission"]["verdict"] == cost.FASTER_WITH_IT
    assert by["emission"]["cost_seconds"] is None
    assert by["emission"]["difference_seconds"] == pytest.approx(-0.019)
    assert by["emission"]["max_diff"] == pytest.approx(0.1) and by["ambient"]["max_diff"] == 0
    # The table: medians with spreads, a cost only where it is one, nothing negative.
    text = cost.table(rows)
    lines = {line.split()[0]: line for line in text.splitlines()[2:-1]}
    assert "102.0 [100.0 – 104.0] ms per frame (median [min – max] of 3 runs)" in text
    assert "51.0 [50.0 – 52.0]" in lines["diffuse"] and "51.0 ms" in lines["diffuse"]
    assert "50.0%" in lines["diffuse"]
    assert "within noise" in lines["ambient"] and "faster with it" in lines["emission"]
    assert not re.search(r"(?<![\de])-\d", text), text       # no negative figure anywhere


def test_one_run_is_no_verdict():
    scene = parse_scene(SCENE)
    fake = FakeRenderer(scene, {"(all)": [0.1], "ambient": [0.2], "diffuse": [0.05],
                                "emission": [0.1]})
    rows = cost.measure(scene, repeat=1, render=fake.render, clock=fake.clock)
    assert {r["verdict"] for r in rows[1:]} == {cost.ONE_RUN}
    assert all(r["cost_seconds"] is None for r in rows[1:])
    assert "one run" in cost.table(rows) and "1 run)" in cost.table(rows)
