"""Run directories read back: rerun of chosen cases bit for bit, read_run, the data dictionary."""

import numpy as np
import pandas as pd
import pyarrow as pa
import pyarrow.parquet as pq
import pytest
from conftest import plan_and_run
from omegaconf import OmegaConf
from rerun import rerun  # pipelines/ is on the path (conftest)
from test_casefile import _file_cases, _write
from test_pipeline import ROOT, _plain

import spinup_mc as sm
from spinup_mc.montecarlo.aggregation import aggregate_run
from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.montecarlo.rundir import recreate_cases, worst_cases


def _run(out, *overrides):
    cfg = _plain("experiment=ci_smoke", "truth_check.n_cases=0", *overrides)
    plan, s = plan_and_run(cfg)
    cfg["n_samples"] = s.n_samples
    run_cases(plan, s, out, OmegaConf.to_yaml(OmegaConf.create(cfg)), progress=False)
    aggregate_run(out)
    return out


def test_sampled_run_cases_are_recreated_bit_for_bit_and_tampering_is_caught(tmp_path):
    out = _run(tmp_path / "run", "n_samples=100", "chunk_size=48", "seed=5")
    rows = recreate_cases(out, [3, 60, 99])
    stored = pd.read_parquet(out / "cases").set_index("case_id").loc[[3, 60, 99]]
    pd.testing.assert_frame_equal(rows, stored)
    part = out / "cases" / "part-00001.parquet"  # ids 48..95
    table = pq.read_table(part)
    frame = table.to_pandas()
    frame.loc[frame.case_id == 60, "h_angle"] = np.nextafter(frame.loc[frame.case_id == 60, "h_angle"], 1.0)
    pq.write_table(pa_table(frame, table), part)
    with pytest.raises(RuntimeError, match="case 60: h_angle recomputed as .* not reproduced bit for bit"):
        recreate_cases(out, [60])
    with pytest.raises(ValueError, match=r"case_ids: \[1000\] are not in"):
        recreate_cases(out, [3, 1000])


def test_sharded_run_cases_are_recreated_bit_for_bit(tmp_path):
    from spinup_mc.settings import Shard

    cfg = _plain("experiment=ci_smoke", "truth_check.n_cases=0", "n_samples=150", "chunk_size=32", "shard.count=2")
    plan, s = plan_and_run(cfg)
    text = OmegaConf.to_yaml(OmegaConf.create(cfg))
    for index in (1, 0):  # each shard widens its own layout over its own chunks
        run_cases(plan, s, tmp_path / "run", text, progress=False, chunks=Shard(index, 2).chunks(5))
    ids = [0, 40, 70, 149]  # chunks 0, 1, 2, 4
    stored = pd.read_parquet(tmp_path / "run" / "cases").set_index("case_id").loc[ids]
    pd.testing.assert_frame_equal(recreate_cases(tmp_path / "run", ids), stored)


def pa_table(frame, like):
    return pa.Table.from_pandas(frame, preserve_index=False).replace_schema_metadata(like.schema.metadata)


def test_file_run_rerun_writes_trajectories_and_refuses_a_changed_file(tmp_path):
    path = _write(_file_cases(), tmp_path / "cases.csv")
    out = _run(tmp_path / "run", "uncertainty=from_file", f"uncertainty.path={path}", "chunk_size=16")
    worst = worst_cases(out, 2, "h_angle")
    stored = pd.read_parquet(out / "cases").set_index("case_id")
    assert worst == stored.h_angle.abs().sort_values(ascending=False).index[:2].tolist()
    written = rerun(out, worst, points=51)
    for case_id, case_dir in zip(worst, written):
        assert case_dir == out / "rerun" / f"case-{case_id:06d}" and (case_dir / "trajectory.png").exists()
        traj = pq.read_table(case_dir / "trajectory.parquet")
        assert traj.schema.field("h_angle_numerical").metadata[b"unit"] == b"rad"
        traj = traj.to_pandas()
        row = stored.loc[case_id]
        assert traj.t.iloc[-1] == row.t_f and len(traj) == 51
        # the closed form over time ends at the stored final state; the truth is near it
        np.testing.assert_allclose(traj.h_angle_analytic.iloc[-1], row.h_angle, rtol=1e-9)
        assert abs(traj.h_angle_numerical.iloc[-1] - row.h_angle) < 1e-3 * row.h_angle
    report = (out / "report.md").read_text()
    assert f"[case-{worst[0]:06d}](rerun/case-{worst[0]:06d}/trajectory.png)" in report
    _write(_file_cases(seed=1), path)
    with pytest.raises(ValueError, match="changed since the run"):
        recreate_cases(out, worst)


def test_read_run_and_the_field_metadata_of_every_column(tmp_path):
    out = _run(tmp_path / "run", "n_samples=40", "chunk_size=32", "method=auto")
    run = sm.read_run(out)
    frame = sm.read_run(out, as_pandas=True).cases
    assert run.cases.count_rows() == 40 == len(frame) and run.config["method"] == "auto"
    assert set(frame.method_used) == {"analytic"}
    assert run.summary.set_index("variable").loc["h_angle", "unit"] == "rad"
    for path in [*sorted((out / "cases").glob("*.parquet")), out / "summary.parquet"]:
        for field in pq.read_schema(path):
            assert field.metadata and field.metadata[b"unit"] and len(field.metadata[b"description"]) > 10, (
                path.name,
                field.name,
            )
    page = (ROOT / "docs" / "data-dictionary.md").read_text()
    for name in frame.columns:
        assert f"| `{name}` |" in page, f"{name} missing from docs/data-dictionary.md"


def test_a_parts_text_column_is_arrows_conversion_of_each_value(tmp_path):
    """``write_table`` converts an object column by its distinct values: the part reads back as the table of
    ``pa.array`` of every value (the same text in row order, None as null)."""
    from spinup_mc.reporting.dictionary import write_table

    text = np.empty(9, dtype=object)
    text[:] = ["numerical", "analytic", None, "analytic", "bodewadt", None, "numerical", "analytic", "é"]
    for name, column in (("mixed", text), ("one value", np.full(4, "analytic", dtype=object))):
        rows = {"case_id": np.arange(len(column)), "method_used": column}
        write_table(rows, tmp_path / "part.parquet", {"k": "v"})
        read = pq.read_table(tmp_path / "part.parquet")
        assert read.column("method_used").combine_chunks().equals(pa.array(column, pa.large_string())), name
        each = pa.table({"case_id": rows["case_id"], "method_used": pa.array(column, pa.large_string())})
        assert read.select(["case_id", "method_used"]).equals(each), name
