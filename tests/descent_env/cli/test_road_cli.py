"""``descent road``: JSON figures, plots, and clear errors."""

from __future__ import annotations

import json

import pytest

from descent_env.cli import main

KEYS = {
    "name", "length_m", "drop_m", "mean_grade", "max_grade", "min_radius_m", "n_points",
    "spacing_m", "smoothing_rms_m", "smoothing_max_m",
}  # fmt: skip


def test_info_json(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["road", "info", "l218-like", "--json"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert KEYS <= set(info)
    assert info["length_m"] == pytest.approx(1850.0)
    assert info["drop_m"] == pytest.approx(0.05 * 1850, rel=0.01)
    assert info["min_radius_m"] == pytest.approx(20.0, rel=0.01)
    assert info["n_points"] == 1851 and info["spacing_m"] == pytest.approx(1.0)


def test_info_of_a_file_with_options(tmp_path, capsys: pytest.CaptureFixture[str]) -> None:
    path = tmp_path / "line.csv"
    path.write_text("x_m,y_m,z_m\n" + "".join(f"{10 * i},0,{-i}\n" for i in range(30)))
    assert main(["road", "info", str(path), "--json", "--width-m", "4", "--spacing-m", "2"]) == 0
    info = json.loads(capsys.readouterr().out)
    assert info["width_min_m"] == pytest.approx(4.0)
    assert info["spacing_m"] == pytest.approx(2.0, rel=0.01)
    assert info["mean_grade"] == pytest.approx(0.1, rel=1e-3)


def test_plot_writes_a_png(tmp_path) -> None:
    out = tmp_path / "road.png"
    assert main(["road", "plot", "l218-like", "-o", str(out)]) == 0
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"


def test_bad_road_is_a_clear_error(capsys: pytest.CaptureFixture[str]) -> None:
    assert main(["road", "info", "nowhere"]) == 2
    err = capsys.readouterr().err
    assert "nowhere: road: neither a bundled road" in err
    assert "Traceback" not in err
