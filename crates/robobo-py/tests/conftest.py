"""Shared helpers of the robobo_lab tests (run with pytest from anywhere; paths are relative to here)."""

from pathlib import Path

import pytest

HERE = Path(__file__).resolve().parent
REPO = HERE.parent.parent.parent


@pytest.fixture
def short_collect(tmp_path):
    """The collect task with a 6-step time limit, as a path (tasks may be given by path)."""
    text = (REPO / "scenarios/tasks/collect.ron").read_text()
    assert "time_limit: 300," in text
    path = tmp_path / "short_collect.ron"
    path.write_text(text.replace("time_limit: 300,", "time_limit: 6,").replace('name: "collect"', 'name: "short_collect"'))
    return str(path)
