"""``descent solve``: JSON keys, files, exit code on non-convergence, bad input."""

from __future__ import annotations

import json

import numpy as np
import pytest

from descent_env.cli import main

KEYS = {
    "status", "converged", "time_s", "iterations", "solve_wall_s", "nodes", "mean_speed_mps",
    "max_speed_mps", "braking_share", "accelerating_share",
}  # fmt: skip
SEGMENT = ["--s-start-m", "1380", "--s-end-m", "1600", "--v0-mps", "18", "--spacing-m", "2"]


def test_solve_json_and_files(envelopes, tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    out = tmp_path / "sol.npz"
    assert (
        main(["solve", "l218-like", *SEGMENT, "--json", "--out", str(out), "--plot", str(tmp_path / "fig")])
        == 0
    )
    info = json.loads(capsys.readouterr().out)
    assert KEYS <= set(info)
    assert info["converged"] is True and info["nodes"] == 111
    assert 12.0 < info["time_s"] < 16.0  # 220 m through the 20 m hairpin from 18 m/s
    assert out.is_file() and out.with_suffix(".json").is_file() and out.with_suffix(".csv").is_file()
    names = {p.rsplit("/", 1)[-1] for p in info["plots"]}
    assert names == {"l218-like_line.png", "l218-like_profiles.png", "l218-like_gg_usage.png"}


def test_solve_fixed_line_file(envelopes, tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    line = tmp_path / "line.csv"
    np.savetxt(
        line, np.column_stack([[0.0, 1850.0], [0.0, 0.0]]), delimiter=",", header="s_m,n_m", comments=""
    )
    assert main(["solve", "l218-like", *SEGMENT, "--json", "--fixed-line", str(line)]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["converged"] and info["qss_time_s"] >= info["time_s"] * (1 - 1e-3)


def test_solve_reports_failure(envelopes, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solve", "l218-like", "--lateral-margin-m", "4"]) == 2
    assert "narrower than the lateral margins" in capsys.readouterr().err


def test_solve_exits_1_when_ipopt_does_not_converge(envelopes, capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["solve", "l218-like", *SEGMENT, "--max-iter", "2", "--json"]) == 1
    captured = capsys.readouterr()
    assert json.loads(captured.out)["converged"] is False
    assert "did not converge" in captured.err and "not an optimum" in captured.err
