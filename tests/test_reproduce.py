"""`troopers reproduce` on a reduced setting: every figure, four strategies, a report whose numbers
are the runs' and whose verdicts come from the paired statistics."""

from __future__ import annotations

import csv
import io
from concurrent.futures import Executor

import numpy as np
import pytest

pytest.importorskip("matplotlib")

from troopers.cli import main  # noqa: E402
from troopers.reproduce import SCENES, STRATEGIES, reproduce, write_report  # noqa: E402

pytestmark = pytest.mark.slow  # the fast tier (pytest -m "not slow") leaves these out: CONTRIBUTING.md

class Serial(Executor):
    def map(self, fn, *iterables, **kwargs):  # type: ignore[override]
        return map(fn, *iterables)


@pytest.fixture(scope="module")
def scenes():
    done = []
    result = reproduce(seeds=2, t_max=40.0, executor=Serial(), progress=lambda d, n: done.append((d, n)))
    total = len(SCENES) * len(STRATEGIES) * 2
    assert done[-1] == (total, total) and [d for d, _ in done] == list(range(1, total + 1))
    return result


def test_every_scene_runs_four_strategies_on_the_same_seeds(scenes):
    assert [s.name for s in scenes] == list(SCENES)
    assert STRATEGIES == ("leader", "field", "nearest", "utility")
    for s in scenes:
        assert s.scenario.t_max == 40.0 and s.file_t_max == 300.0 and s.shortened_to == 40.0
        assert sorted((r["strategy"], r["seed"]) for r in s.comparison.runs) == \
            sorted((x, k) for x in STRATEGIES for k in (0, 1))
        for strategy in STRATEGIES:  # the map figure shows the compared run
            seed0 = [r for r in s.comparison.runs if r["seed"] == 0 and r["strategy"] == strategy][0]
            if s.name != "paper-fig3" or strategy == "leader":
                assert s.maps[strategy].steps == seed0["steps"]


def test_fig3_others_are_shown_and_measured_at_the_leaders_time(scenes):
    fig3 = next(s for s in scenes if s.name == "paper-fig3")
    t_lead = fig3.maps["leader"].sim_time
    assert fig3.maps["field"].sim_time == pytest.approx(t_lead)
    (summary, t, e), = [r for r in fig3.runs("field") if r[0]["seed"] == 0]
    assert fig3.maps["field"].explored_fraction == pytest.approx(np.interp(t_lead, t, e), abs=1e-6)
    less = fig3.claims()[0].parts[1]
    assert less.says.startswith("when `leader`'s run ends, `field` has explored less")


def test_fig3_panels_say_the_runs_are_shown_at_the_leaders_time(scenes, tmp_path):
    from troopers.reproduce import _map_figure

    fig3 = next(s for s in scenes if s.name == "paper-fig3")
    fig = _map_figure(fig3, tmp_path / "fig3.png", same_time=True)
    titles = {s: ax.get_title() for s, ax in zip(fig3.strategies, fig.axes)}
    for strategy, title in titles.items():
        cut = strategy != "leader" and fig3.maps[strategy].termination == "timeout"
        assert ("timeout" not in title) and (("leader's" in title) == cut), title
    assert f"t = {fig3.maps['leader'].sim_time:g} s" in fig._suptitle.get_text()
    labels = {t.get_text() for t in fig.legends[0].get_texts()}
    assert {"explored free", "obstacle, seen", "start", "driven as leader", "robot 0"} <= labels


def test_report_states_the_claims_the_measured_numbers_and_the_baselines(scenes, tmp_path):
    written = write_report(scenes, tmp_path, seeds=2, wall_s=1.0)
    names = {p.name for p in tmp_path.iterdir()}
    assert {f"fig{k}.png" for k in range(2, 8)} | {"report.md"} <= names and {p.name for p in written} == names
    report = (tmp_path / "report.md").read_text()
    assert "Time limit shortened to 40 s** (the scenario files use 300 s)" in report
    for k in range(2, 8):
        assert f"## Fig. {k}" in report and f"(fig{k}.png)" in report
    for s in scenes:
        for claim in s.claims():
            assert f"| [{claim.figure}](#fig-{claim.figure}) |" in report
            section = report.split(f"## Fig. {claim.figure}")[1].split("## Fig.")[0]
            assert f"**{claim.verdict}**" in section
            assert all(p.measured in section for p in claim.parts)
    rows = list(csv.DictReader(io.StringIO((tmp_path / "paper-fig2.csv").read_text())))
    assert [r["strategy"] for r in rows] == list(STRATEGIES)
    fig2 = report.split("## Fig. 2")[1].split("## Fig.")[0]
    for strategy in ("field", "nearest", "utility"):
        assert f"| `{strategy}` |" in fig2  # the paired table against the leader
    assert "**Where a baseline beats the paper's method.**" in report


def test_cli_reproduce_and_its_bad_options(tmp_path, capsys):
    out = tmp_path / "rep"
    assert main(["reproduce", "--seeds", "1", "--t-max", "10", "--workers", "2", "--out", str(out), "--quiet"]) == 0
    assert (out / "report.md").is_file() and (out / "fig7.png").is_file()
    for args, message in [(["--seeds", "0"], "--seeds 0"), (["--t-max", "-5"], "--t-max -5.0"),
                          (["--t-max", "nan"], "--t-max nan"), (["--workers", "0"], "--workers 0")]:
        assert main(["reproduce", *args, "--out", str(tmp_path / "x")]) == 2
        assert message in capsys.readouterr().err
    assert not (tmp_path / "x").exists()
