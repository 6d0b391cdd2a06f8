"""python -m rfl.bench runs and writes its named figures (no timing is asserted)."""

from __future__ import annotations

import json

import pytest

from rfl.bench import main


@pytest.mark.slow
def test_bench_writes_a_json_object_of_named_figures(tmp_path, capsys):
    out = tmp_path / "bench.json"
    main(["--only", "physics", "render", "--out", str(out)])
    data = json.loads(out.read_text())
    figures = data["figures"]
    assert set(figures) == {
        "mj_step_us",
        "composer_substep_us",
        "composer_substep_ratio",
        "render_hand_camera_ms",
    }
    assert all(value > 0 for value in figures.values())
    assert figures["composer_substep_ratio"] == pytest.approx(
        figures["composer_substep_us"] / figures["mj_step_us"]
    )
    assert "mj_step_us" in capsys.readouterr().out  # the printed table


def test_unknown_bench_group_is_refused():
    with pytest.raises(SystemExit):
        main(["--only", "warp-drive"])
