"""``descent bench verify``: the stored optima re-solved (a few tasks; all in benchmarks)."""

from __future__ import annotations

import pytest

from descent_env.cli import main
from ocp.bench import verify


def test_verify_re_solves_the_stored_optima() -> None:
    rows = verify("descent-v1", ["redebus", "redebus-mu80"], progress=None)
    assert [r["task"] for r in rows] == ["redebus", "redebus-mu80"]
    for r in rows:
        assert r["hash_ok"] and r["ok"], r
        assert r["rel_diff"] <= 1e-4


def test_verify_refuses_unknown_tasks(capsys) -> None:
    assert main(["bench", "verify", "--tasks", "nope"]) == 2
    assert "['nope'] not tasks of descent-v1" in capsys.readouterr().err


@pytest.mark.slow
def test_verify_every_task() -> None:
    assert all(r["ok"] for r in verify("descent-v1", progress=None))
