"""benchmarks/peer_cpo_curves.py on hand-made progress files: the rows, the plot, the refusals."""

from __future__ import annotations

import json
from pathlib import Path

import pytest
from script_modules import BENCHMARKS, load_script

curves = load_script(BENCHMARKS / "peer_cpo_curves.py", "safenav_peer_cpo_curves")


def _ours(folder: Path) -> Path:
    folder.mkdir()
    (folder / "config.json").write_text(json.dumps({"learner": {"cost_limit": 25.0}}))
    (folder / "progress.csv").write_text(
        "global_step,train/epoch_episode_cost,charts/episode_return\n"
        "20000,40.0,0.1\n40000,,0.2\n60000,30.0,0.3\n80000,20.0,0.4\n"
    )
    return folder


def _peer(path: Path, steps: bool) -> Path:
    head = "Metrics/EpCost,Metrics/EpRet" + (",TotalEnvSteps" if steps else "")
    rows = ["50.0,1.0" + (",20000" if steps else ""), "45.0,2.0" + (",40000" if steps else "")]
    path.write_text("\n".join([head, *rows]) + "\n")
    return path


def test_rows_pair_the_kth_epochs_and_skip_our_epochs_without_an_episode(tmp_path: Path) -> None:
    ours, limit = curves.our_curve(_ours(tmp_path / "run"))
    assert limit == 25.0 and [p[0] for p in ours] == [20000, 60000, 80000]
    peer = curves.peer_curve(_peer(tmp_path / "p.csv", steps=False), 20000)
    assert peer == [(20000, 50.0, 1.0), (40000, 45.0, 2.0)]
    assert curves.peer_curve(_peer(tmp_path / "q.csv", steps=True), 999)[1][0] == 40000
    lines = curves.table(ours, peer, limit).splitlines()
    assert len(lines) == 4  # header, rule, the two epochs both have
    assert lines[3] == "| 1 | 60000 / 40000 | 30.0 | 45.0 | 25 | 0.30 | 2.00 |"
    out = curves.plot(ours, peer, limit, tmp_path / "c.png")
    assert out.stat().st_size > 5_000


def test_bad_files_are_refused_by_name(tmp_path: Path) -> None:
    with pytest.raises(SystemExit, match="not a CPO run folder"):
        curves.our_curve(tmp_path)
    bad = tmp_path / "bad.csv"
    bad.write_text("Metrics/EpCost\n1.0\n")
    with pytest.raises(SystemExit, match="column 'Metrics/EpRet' missing"):
        curves.peer_curve(bad, 20000)
    empty = tmp_path / "empty.csv"
    empty.write_text("Metrics/EpCost,Metrics/EpRet\n")
    with pytest.raises(SystemExit, match="no epoch logged"):
        curves.peer_curve(empty, 20000)
