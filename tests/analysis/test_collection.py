"""Collecting runs: loading, every check, refusals naming the problem, allow flags, the CLI."""

from __future__ import annotations

import json
import shutil
from collections.abc import Sequence
from pathlib import Path

import pandas as pd
import pytest

from rfl.analysis import checks, loading, schema
from rfl.analysis.collection import collect
from rfl.analysis.schema import ResultsError
from rfl.collect import main as collect_main
from rfl.errors import RflError
from tests.analysis.fake_sweep import (
    EVAL_EPISODES,
    PACKAGES,
    SEEDS,
    UNCERTAINTIES,
    VARIANTS,
    ZERO_SHOT_SUCCESS,
    make_sweep,
    rewrite_run,
    write_run,
)


def n_runs() -> int:
    return len(VARIANTS) * len(UNCERTAINTIES) * len(SEEDS)


# --- loading ------------------------------------------------------------------------------


def test_find_runs_at_any_depth(sweep: Path):
    runs = loading.find_runs(sweep)
    assert len(runs) == n_runs()
    assert all((r / "metrics.csv").is_file() for r in runs)


def test_find_runs_on_missing_dir_names_it(tmp_path: Path):
    with pytest.raises(ResultsError, match="nope"):
        loading.find_runs(tmp_path / "nope")


def test_load_metrics_adds_run_dir_and_keeps_strings(sweep: Path):
    df = loading.load_metrics(sweep)
    assert len(df) == n_runs() * (2 * len(EVAL_EPISODES) + 1)  # + the final evaluation
    assert df["run_dir"].nunique() == n_runs()
    assert set(df["run_dir"]) >= {"position/hybrid/seed_0", "both/effort/seed_2"}
    assert (df["config_hash"] == "0123").all()
    assert df["finished"].all()
    zero_shot = df[(df["episode"] == 0) & (df["split"] == "eval")]
    assert zero_shot["success_rate"].to_numpy() == pytest.approx(ZERO_SHOT_SUCCESS)


def test_load_metrics_names_a_missing_column(sweep: Path):
    path = sweep / "both" / "effort" / "seed_1" / "metrics.csv"
    pd.read_csv(path).drop(columns=["ori_std"]).to_csv(path, index=False)
    with pytest.raises(ResultsError, match=r"seed_1.*ori_std"):
        loading.load_metrics(sweep)


def test_load_metrics_refuses_a_run_mixing_seeds(sweep: Path):
    path = sweep / "both" / "effort" / "seed_1" / "metrics.csv"
    df = pd.read_csv(path)
    df.loc[0, "seed"] = 7
    df.to_csv(path, index=False)
    with pytest.raises(ResultsError, match="mixes seed"):
        loading.load_metrics(sweep)


def test_load_curriculum_carries_run_identity(sweep: Path):
    cur = loading.load_curriculum(sweep)
    assert cur.groupby("run_dir").ngroups == n_runs()
    assert set(cur["variant"]) == set(VARIANTS)
    assert set(cur["env_id"]) == {0, 1}


def test_load_provenance_keyed_like_metrics(sweep: Path):
    prov = loading.load_provenance(sweep)
    assert set(prov) == set(loading.load_metrics(sweep)["run_dir"])
    assert prov["position/hybrid/seed_0"]["git_commit"] == "abc123"


def test_results_error_is_an_rfl_error():
    assert issubclass(ResultsError, RflError)


# --- collect: clean sweep -----------------------------------------------------------------


def test_collect_writes_table_curriculum_and_provenance(sweep: Path, tmp_path: Path):
    out = tmp_path / "out" / "results.csv"
    got = collect(sweep, out=out)
    assert got.issues == []
    assert got.written == [
        out,
        out.with_name("results_curriculum.csv"),
        out.with_name("results_provenance.json"),
        out.with_name("results_runs.csv"),
    ]
    table, curriculum = loading.load_results(out)
    assert len(table) == n_runs() * (2 * len(EVAL_EPISODES) + 1)
    assert table["config_hash"].eq("0123").all()
    assert curriculum is not None and curriculum["run_dir"].nunique() == n_runs()
    prov = json.loads(out.with_name("results_provenance.json").read_text())
    assert prov["git_commits"] == {"abc123": n_runs()}
    assert prov["packages"] == PACKAGES
    assert prov["git_dirty_runs"] == []
    assert prov["seeds"]["hybrid/position"] == list(SEEDS)
    assert len(prov["runs"]) == n_runs()


def test_collect_default_out_is_in_the_sweep(sweep: Path):
    got = collect(sweep)
    assert (sweep / "results.csv").is_file()
    assert got.written[0] == sweep / "results.csv"
    # Collecting again does not mistake the results table for a run.
    assert len(loading.find_runs(sweep)) == n_runs()


def test_collect_in_memory_writes_nothing(sweep: Path):
    got = collect(sweep, write=False)
    assert got.written == []
    assert not (sweep / "results.csv").exists()


# --- collect: refusals ---------------------------------------------------------------------


def refusal(sweep: Path, **kw) -> ResultsError:
    with pytest.raises(ResultsError) as info:
        collect(sweep, **kw)
    assert not (sweep / "results.csv").exists()
    return info.value


def test_refuses_duplicate_seeds_naming_them(sweep: Path):
    shutil.copytree(sweep / "both" / "hybrid" / "seed_1", sweep / "both" / "hybrid" / "again")
    err = refusal(sweep)
    assert [i.kind for i in err.issues] == ["duplicates"]
    msg = str(err)
    assert "variant 'hybrid', uncertainty 'both', seed 1" in msg
    assert "both/hybrid/again" in msg and "both/hybrid/seed_1" in msg
    assert "--allow-duplicates" in msg


def test_duplicates_are_not_allowed_by_other_flags(sweep: Path):
    shutil.copytree(sweep / "both" / "hybrid" / "seed_1", sweep / "both" / "hybrid" / "again")
    others = [k for k in checks.ALLOW_FLAGS if k != "duplicates"]
    err = refusal(sweep, allow=others)
    assert [i.kind for i in err.issues] == ["duplicates"]
    got = collect(sweep, allow=["duplicates"])
    assert got.metrics["run_dir"].nunique() == n_runs() + 1
    allowed = json.loads((sweep / "results_provenance.json").read_text())["allowed_issues"]
    assert allowed[0]["kind"] == "duplicates"


def test_refuses_a_gap_in_the_seeds(sweep: Path):
    shutil.rmtree(sweep / "position" / "effort" / "seed_1")
    err = refusal(sweep)
    assert {i.kind for i in err.issues} == {"missing_seeds"}
    msg = str(err)
    assert "variant 'effort', uncertainty 'position' lacks seed(s) {1} of 0..2" in msg
    assert "different seed sets" in msg


def test_refuses_variants_with_different_seed_sets(sweep: Path):
    write_run(sweep / "both" / "hybrid" / "seed_3", variant="hybrid", uncertainty="both", seed=3)
    err = refusal(sweep)
    assert [i.kind for i in err.issues] == ["missing_seeds"]
    assert "'effort'/'both' lacks {3}" in str(err)
    assert "'hybrid'/'both' lacks" not in str(err)


def test_refuses_mixed_commits_naming_both(sweep: Path):
    rewrite_run(sweep, "both", "effort", 2, commit="def456")
    err = refusal(sweep)
    assert [i.kind for i in err.issues] == ["mixed_commits"]
    assert "abc123" in str(err) and "def456" in str(err)
    got = collect(sweep, allow=["--allow-mixed-commits"])
    assert got.provenance["git_commits"] == {"abc123": n_runs() - 1, "def456": 1}


def test_runs_on_different_cpus_are_collected_and_counted_per_cpu(sweep: Path):
    rewrite_run(sweep, "both", "effort", 2, cpu="AMD EPYC")
    got = collect(sweep)
    assert got.provenance["cpus"] == {"<not recorded>": n_runs() - 1, "AMD EPYC": 1}


def test_refuses_dirty_trees_and_mixed_versions(sweep: Path):
    rewrite_run(
        sweep, "position", "hybrid", 0, dirty=True, packages={**PACKAGES, "torch": "2.12.0"}
    )
    err = refusal(sweep)
    assert [i.kind for i in err.issues] == ["dirty", "mixed_versions"]
    assert "position/hybrid/seed_0" in str(err)
    assert "package 'torch' has versions 2.12.0 (1 run(s)), 2.13.0" in str(err)
    got = collect(sweep, allow=["dirty", "mixed_versions"])
    assert got.provenance["packages"]["torch"] == ["2.12.0", "2.13.0"]


def test_refuses_unfinished_runs_naming_them(sweep: Path):
    (sweep / "both" / "effort" / "seed_0" / "DONE").unlink()
    err = refusal(sweep)
    assert [i.kind for i in err.issues] == ["unfinished"]
    assert "both/effort/seed_0" in str(err) and "DONE" in str(err)
    got = collect(sweep, allow=["unfinished"])
    assert not got.metrics.loc[got.metrics["run_dir"] == "both/effort/seed_0", "finished"].any()


def test_finished_only_leaves_unfinished_runs_out_and_records_them(sweep: Path):
    (sweep / "both" / "effort" / "seed_0" / "DONE").unlink()
    got = collect(sweep, finished_only=True, allow=["missing_seeds"], write=False)
    assert "both/effort/seed_0" not in set(got.metrics["run_dir"])
    assert "both/effort/seed_0" not in set(got.curriculum["run_dir"])
    assert got.metrics["finished"].all()
    assert got.provenance["left_out_unfinished"] == ["both/effort/seed_0"]
    assert "both/effort/seed_0" not in got.provenance["runs"]
    # Seed 0 of that group is now missing: still a problem of its own kind.
    assert {i.kind for i in refusal(sweep, finished_only=True).issues} == {"missing_seeds"}


def test_refuses_missing_provenance(sweep: Path):
    (sweep / "both" / "effort" / "seed_0" / "provenance.json").unlink()
    err = refusal(sweep)
    assert [i.kind for i in err.issues] == ["missing_provenance"]
    collect(sweep, allow=["missing_provenance"])


def test_every_problem_is_listed_at_once(sweep: Path):
    (sweep / "both" / "effort" / "seed_0" / "DONE").unlink()
    shutil.rmtree(sweep / "position" / "effort" / "seed_1")
    err = refusal(sweep)
    assert {i.kind for i in err.issues} == {"unfinished", "missing_seeds"}
    # Allowing one kind still refuses for the other.
    err = refusal(sweep, allow=["unfinished"])
    assert {i.kind for i in err.issues} == {"missing_seeds"}


def test_unknown_allow_kind_is_rejected(sweep: Path):
    with pytest.raises(ValueError, match="everything"):
        collect(sweep, allow=["everything"])


# --- check_results directly -----------------------------------------------------------------


def test_check_results_on_a_clean_sweep_is_empty(sweep: Path):
    assert checks.check_results(loading.load_metrics(sweep), loading.load_provenance(sweep)) == []


# --- the CLI ---------------------------------------------------------------------------------


def test_cli_collect_writes_and_summarises(sweep: Path, capsys):
    assert collect_main([str(sweep)]) == 0
    out = capsys.readouterr().out
    assert f"runs: {n_runs()}" in out
    assert "hybrid / position: 3 seed(s) {0, 1, 2}" in out
    assert "problems: none" in out
    assert f"wrote {sweep / 'results.csv'}" in out


def test_cli_collect_refuses_with_exit_1(sweep: Path, capsys):
    (sweep / "both" / "effort" / "seed_0" / "DONE").unlink()
    assert collect_main([str(sweep)]) == 1
    captured = capsys.readouterr()
    assert "both/effort/seed_0" in captured.err and "--allow-unfinished" in captured.err
    assert f"runs: {n_runs()}" in captured.out
    assert not (sweep / "results.csv").exists()
    assert collect_main([str(sweep), "--allow-unfinished", "--out", str(sweep / "r.csv")]) == 0
    assert (sweep / "r.csv").is_file() and (sweep / "r_provenance.json").is_file()
    assert "problems accepted: 1" in capsys.readouterr().out


def test_cli_collect_missing_dir_exit_2(tmp_path: Path, capsys):
    assert collect_main([str(tmp_path / "nowhere")]) == 2
    assert "nowhere" in capsys.readouterr().err


def test_cli_collect_help_lists_allow_flags(capsys):
    with pytest.raises(SystemExit) as info:
        collect_main(["--help"])
    assert info.value.code == 0
    out = capsys.readouterr().out
    for kind in checks.ALLOW_FLAGS:
        assert checks.allow_flag(kind) in out


# --- a sweep's plan and malformed cells ----------------------------------------------------


def plan(sweep: Path, seeds: Sequence[int]) -> None:
    """The plan file the launchers write: every (uncertainty, variant, seed) run of
    :func:`make_sweep`'s layout, with the given seeds."""
    from omegaconf import OmegaConf

    from rfl.sweep.jobs import SweepJob, write_plan

    jobs = [
        SweepJob(
            index=i,
            overrides=[f"seed={seed}"],
            run_dir=sweep / unc / variant / f"seed_{seed}",
            config_hash="0123",
            sweep_config=OmegaConf.create({}),
            seed=seed,
        )
        for i, (unc, variant, seed) in enumerate(
            (u, v, s) for u in UNCERTAINTIES for v in VARIANTS for s in seeds
        )
    ]
    write_plan(sweep, jobs)


def test_refuses_a_sweep_whose_highest_seed_is_missing_as_its_plan_shows(sweep: Path):
    plan(sweep, SEEDS)
    for unc in UNCERTAINTIES:
        for variant in VARIANTS:
            shutil.rmtree(sweep / unc / variant / "seed_2")
    # Seeds 0 and 1 everywhere: no gap, every group the same set; only the plan tells.
    (sweep / schema.PLAN_FILE).rename(sweep / "plan.json")
    assert checks.check_results(loading.load_metrics(sweep), loading.load_provenance(sweep)) == []
    (sweep / "plan.json").rename(sweep / schema.PLAN_FILE)
    err = refusal(sweep)
    assert [i.kind for i in err.issues] == ["missing_seeds"]
    msg = str(err)
    assert "4 run(s) the sweep was launched for" in msg and "seeds {0, 1, 2}" in msg
    assert "both/effort/seed_2 (seed 2)" in msg
    got = collect(sweep, allow=["missing_seeds"])
    assert got.metrics["seed"].max() == 1


def test_a_plan_is_the_union_of_the_sweeps_launches(sweep: Path):
    plan(sweep, SEEDS)
    plan(sweep, [0])  # a relaunch of seed 0 only: seeds 1 and 2 stay planned
    assert set(loading.load_plan(sweep).values()) == set(SEEDS)
    assert collect(sweep).issues == []


@pytest.mark.parametrize(
    ("value", "shown"), [("abc", "'abc'"), ("", "an empty cell"), ("1.5", "'1.5'")]
)
def test_a_bad_success_rate_cell_is_refused_naming_file_line_and_column(
    sweep: Path, tmp_path: Path, value: str, shown: str, capsys
):
    from rfl.plot import main as plot_main

    path = sweep / "both" / "hybrid" / "seed_1" / "metrics.csv"
    table = pd.read_csv(path, dtype=str, keep_default_na=False)
    table.loc[3, "success_rate"] = value
    table.to_csv(path, index=False)
    assert collect_main([str(sweep)]) == 2
    err = capsys.readouterr().err
    assert f"'{path}' line 5: column 'success_rate' holds {shown}" in err
    assert "number" in err and "Traceback" not in err
    # rfl.plot refuses it too, from the sweep or from a results.csv edited by hand.
    assert plot_main(["fig5", str(sweep), "--out", str(tmp_path / "f")]) == 1
    assert "column 'success_rate'" in capsys.readouterr().err
    clean = make_sweep(tmp_path / "clean")
    collect(clean)
    edited = pd.read_csv(clean / "results.csv", dtype=str, keep_default_na=False)
    edited.loc[0, "success_rate"] = value
    edited.to_csv(clean / "results.csv", index=False)
    assert plot_main(["fig5", str(clean / "results.csv"), "--out", str(tmp_path / "g")]) == 1
    assert "column 'success_rate'" in capsys.readouterr().err


def test_a_run_resumed_at_another_commit_is_mixed_and_listed(sweep: Path):
    run = sweep / "both" / "effort" / "seed_2" / "provenance.json"
    record = json.loads(run.read_text())
    record["earlier_starts"] = [{**record, "git_commit": "def456", "git_dirty": True}]
    run.write_text(json.dumps(record))
    err = refusal(sweep)
    assert [i.kind for i in err.issues] == ["mixed_commits", "dirty"]
    assert "resumed at another commit: both/effort/seed_2" in str(err)
    got = collect(sweep, allow=["--allow-mixed-commits", "--allow-dirty"])
    assert got.provenance["resumed_across_commits"] == {"both/effort/seed_2": ["def456", "abc123"]}
    assert got.provenance["git_dirty_runs"] == ["both/effort/seed_2"]
