"""The retention policy: rows all, sample or none give the same exact statistics and verdicts, the
percentiles within the stated accuracy, byte-identical aggregates for any chunk size; corrupt files."""

import shutil

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import plan_and_run
from omegaconf import OmegaConf
from test_pipeline import _plain
from test_scale import _run

import spinup_mc as sm
from spinup_mc.analysis.requirements import tolerance_bound
from spinup_mc.montecarlo.aggregation import aggregate_run
from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.montecarlo.rundir import recreate_cases, worst_cases
from spinup_mc.montecarlo.statfiles import CorruptFileError, generations, load, load_run, save

REQUIREMENTS = (
    "requirements.entries=[{name:h,variable:h_angle,max:4.0e-3,probability:0.9,confidence:0.9},"
    "{name:spin,variable:wz,min:1.0,probability:0.9,confidence:0.9}]"
)
BASE = ("experiment=ci_smoke", "n_samples=700", "analysis.sobol.n_base=0", REQUIREMENTS)
EXACT_FILES = ("covariance.parquet", "sensitivity.parquet", "truth_check.parquet", "linear_covariance.parquet")


@pytest.fixture(scope="module")
def runs(tmp_path_factory):
    root = tmp_path_factory.mktemp("retention")
    modes = {
        "all": ("chunk_size=64",),
        "sample": ("chunk_size=64", "retention.rows=sample", "retention.sample_size=700"),
        "none": ("chunk_size=64", "retention.rows=none"),
        "none_chunks": ("chunk_size=100", "retention.rows=none"),
    }
    for name, extra in modes.items():
        assert _run(root / name, *BASE, *extra) is not None
    return {name: root / name for name in modes}


def _bytes(run, name):
    return (run / name).read_bytes()


def test_aggregates_are_identical_byte_for_byte_for_any_chunk_size(runs):
    a, b = runs["none"], runs["none_chunks"]
    names = sorted(p.name for p in a.iterdir() if p.suffix in (".parquet", ".csv"))
    assert "summary.parquet" in names and "requirements.parquet" in names
    for name in names:
        assert _bytes(a, name) == _bytes(b, name), name


def test_every_mode_gives_the_same_counts_moments_and_verdicts(runs):
    ref = runs["all"]
    summary = pd.read_parquet(ref / "summary.parquet").set_index("variable")
    req = pd.read_parquet(ref / "requirements.parquet").set_index("name")
    assert (summary["quantiles"] == "exact").all() and summary["quantile_accuracy"].isna().all()
    cases = pd.read_parquet(ref / "cases")
    for mode in ("sample", "none"):
        run = runs[mode]
        for name in EXACT_FILES:
            assert _bytes(run, name) == _bytes(ref, name), (mode, name)
        other = pd.read_parquet(run / "summary.parquet").set_index("variable")
        assert (other["quantiles"] == "sketch").all() and (other["quantile_accuracy"] == 1 / 1025).all()
        exact = ["n", "mean", "std", "var", "min", "max", "three_sigma", "se_mean", "se_std", "std_linear"]
        pd.testing.assert_frame_equal(other[exact], summary[exact], check_exact=True)
        for p in ("p0.135", "p2.5", "p50", "p97.5", "p99.865"):
            scale = np.abs(summary[p]) + 1e-300
            assert (np.abs(other[p] - summary[p]) <= 1e-3 * scale * 1.0001).all(), (mode, p)
        got = pd.read_parquet(run / "requirements.parquet").set_index("name")
        same = ["n", "n_violations", "p_hat", "p_lower", "p_upper", "verdict", "n_needed"]
        pd.testing.assert_frame_equal(got[same], req[same], check_exact=True)
        assert got.loc["h", "tolerance_bound"] >= req.loc["h", "tolerance_bound"]  # the conservative end
        assert got.loc["spin", "tolerance_bound"] <= req.loc["spin", "tolerance_bound"]
        assert got.loc["h", "tolerance_bound"] <= req.loc["h", "tolerance_bound"] * (1 + 2.1e-3)
    # the exact tolerance bound really is the order statistic of every row
    assert req.loc["h", "tolerance_bound"] == tolerance_bound(cases.h_angle, 0.9, 0.9, "max")


def test_read_run_rerun_and_the_report_in_every_mode(runs):
    assert sm.read_run(runs["all"]).cases.count_rows() == 700
    sample = sm.read_run(runs["sample"], as_pandas=True)
    assert sample.retention == "sample" and len(sample.cases) == 700  # sample_size = n_samples: every case
    none = sm.read_run(runs["none"], as_pandas=True)
    assert none.retention == "none" and len(none.cases) == 16  # the truth check's cases only
    assert not (runs["none"] / "cases").exists()
    expected = worst_cases(runs["all"], 5, "h_angle")
    stored = pd.read_parquet(runs["all"] / "cases").set_index("case_id")
    assert expected == stored.h_angle.abs().sort_values(ascending=False, kind="stable").index[:5].tolist()
    assert worst_cases(runs["none"], 5, "h_angle") == expected
    rows = recreate_cases(runs["none"], expected[:2])  # the worst values it kept, bit for bit
    assert rows.h_angle.tolist() == stored.loc[expected[:2], "h_angle"].tolist()
    stats = load_run(runs["none"])[0]
    kept = set(stats.worst.frame().case_id) | set(stats.kept_rows().case_id)
    with pytest.raises(ValueError, match="not kept by its retention policy"):
        recreate_cases(runs["none"], [next(i for i in stored.index if i not in kept)])
    assert "`retention.rows=none`" in (runs["none"] / "report.md").read_text()


def _flip_middle_byte(path):
    """Flip one bit in the middle of the data pages (the footer holds no pages: no checksum covers it)."""
    meta = pq.ParquetFile(path).metadata
    column = meta.row_group(0).column(meta.num_columns // 2)
    start = column.dictionary_page_offset or column.data_page_offset  # the chunk opens with its dictionary page
    data = bytearray(path.read_bytes())
    data[start + column.total_compressed_size // 2] ^= 0x01
    path.write_bytes(bytes(data))


def test_a_corrupt_part_is_named_then_recomputed(tmp_path, runs):
    run = tmp_path / "run"
    _run(run, *BASE, "chunk_size=64")
    part = run / "cases" / "part-00003.parquet"
    _flip_middle_byte(part)
    before = {p.name: p.stat().st_mtime_ns for p in run.iterdir() if p.is_file()}
    with pytest.raises(CorruptFileError, match="part-00003.parquet: corrupt"):
        aggregate_run(run)
    assert {p.name: p.stat().st_mtime_ns for p in run.iterdir() if p.is_file()} == before  # nothing written
    _run(run, *BASE, "chunk_size=64")  # the resume recomputes the part
    for name in ("summary.parquet", "requirements.parquet", *EXACT_FILES):
        assert _bytes(run, name) == _bytes(runs["all"], name), name


def test_corrupt_statistics_are_named(tmp_path):
    run = tmp_path / "run"
    _run(run, *BASE, "chunk_size=64", "retention.rows=none", "analysis.linear=false", "truth_check.n_cases=0")
    (gen,) = generations(run)["shard-00000-of-00001"]
    _flip_middle_byte(gen / "sketches.parquet")
    with pytest.raises(CorruptFileError, match="sketches.parquet: corrupt"):
        aggregate_run(run)


BLOCK_RUN = ("experiment=ci_smoke", f"n_samples={3 * 4096 + 100}", "retention.rows=none", "truth_check.n_cases=0")
BLOCK_RUN += ("analysis.linear=false", "analysis.sobol.n_base=0", REQUIREMENTS)


def _block_run(run, chunk_size=4096, first=(0, 2)):
    """Whole blocks (``chunk_size`` a multiple of 4096) in two sessions, the chunks ``first`` and then the
    rest: block files saved once, linked into the resumed generation."""
    cfg = _plain(*BLOCK_RUN, f"chunk_size={chunk_size}")
    plan, s = plan_and_run(cfg)
    text = OmegaConf.to_yaml(OmegaConf.create(cfg))
    run_cases(plan, s, run, text, progress=False, chunks=list(first))
    run_cases(plan, s, run, text, progress=False)  # resumes: the chunks after ``first``
    (gen,) = generations(run)["shard-00000-of-00001"]
    return gen


def test_block_files_of_aligned_chunks_equal_the_rows_of_small_chunks(tmp_path):
    """chunk_size=4096 keeps whole blocks, saved once and linked into later generations (here across a
    resume); chunk_size=64 keeps rows for the aggregation to complete them. Same bytes."""
    gen = _block_run(tmp_path / "blocks")
    assert len(list(gen.glob("blocks-*.parquet"))) >= 2 and not len(load_run(tmp_path / "blocks")[0].edges)
    aggregate_run(tmp_path / "blocks")
    _run(tmp_path / "rows", *BLOCK_RUN, "chunk_size=64")
    for name in ("summary.parquet", "covariance.parquet", "sensitivity.parquet", "requirements.parquet"):
        assert _bytes(tmp_path / "blocks", name) == _bytes(tmp_path / "rows", name), name


def test_a_stored_runs_fold_reads_its_block_files_one_at_a_time(tmp_path):
    """``load_run`` leaves the blocks' moments in their files (``statfiles.BlockFile``): the fold reads each
    as it reaches it and lets it go after its last block (memory flat in n), to the bits of every block
    loaded at once; such statistics are not saved, and a damaged moments file is named when folded."""
    gen = _block_run(tmp_path / "run", chunk_size=8192, first=(0,))  # two files of two blocks each
    stored = load_run(tmp_path / "run")[0]
    assert not stored.blocks and [f.blocks for f in stored.on_disk] == [[0, 1], [2, 3]]
    held = [[f._held is not None for f in stored.on_disk] for _ in stored._all_blocks()]
    assert held == [[True, False], [False, False], [False, True], [False, False]]
    stored, eager = load_run(tmp_path / "run")[0], load(gen)
    assert stored.moments().pack().tobytes() == eager.moments().pack().tobytes() and len(eager.blocks) == 4
    with pytest.raises(RuntimeError, match="not saved"):
        save(tmp_path / "run", "shard-00000-of-00001", stored, {})
    _flip_middle_byte(sorted(gen.glob("blocks-*.parquet"))[-1])  # its "n" column: the blocks are read whole
    with pytest.raises(CorruptFileError, match="blocks-.*parquet: corrupt"):
        aggregate_run(tmp_path / "run")


def test_the_columns_a_run_holds_are_its_parts_and_give_the_same_aggregates(tmp_path, runs):
    """A rows=all run that writes every part holds their float columns for its own aggregation
    (``retention.HeldColumns``): its parts' values in their order; the run's aggregate files (from them)
    are those ``aggregate_run`` writes from the parts, byte for byte. A run that resumes holds none."""
    run = runs["all"]
    aggregates = sorted(p.name for p in run.iterdir() if p.suffix in (".parquet", ".csv"))
    before = {name: _bytes(run, name) for name in aggregates}
    aggregate_run(run)  # from the parts, which the run did not read back
    assert "summary.parquet" in aggregates and {name: _bytes(run, name) for name in aggregates} == before
    cfg = _plain(*BASE, "chunk_size=64", "truth_check.n_cases=0")
    plan, s = plan_and_run(cfg)
    text = OmegaConf.to_yaml(OmegaConf.create(cfg))
    held = run_cases(plan, s, tmp_path / "run", text, progress=False)["columns"]
    parts = pd.read_parquet(tmp_path / "run" / "cases")  # in part order, each part in its rows' order
    floats = [c for c in parts.columns if parts[c].dtype.kind == "f"]
    assert list(held) == floats and all(np.array_equal(held[c], parts[c].to_numpy()) for c in floats)
    (tmp_path / "run" / "cases" / "part-00004.parquet").unlink()
    assert run_cases(plan, s, tmp_path / "run", text, progress=False)["columns"] is None  # resumed: one part


def test_a_chunk_whose_cases_are_all_rejected_is_counted():
    from spinup_mc.model.columns import OUTPUTS
    from spinup_mc.montecarlo.statistics import RunStatistics

    stats = RunStatistics(("Mx", *OUTPUTS), [], 1e-3, 10, 100)
    empty = pd.DataFrame({"case_id": np.zeros(0, np.int64), "Mx": [], **{k: [] for k in OUTPUTS}, "valid": []})
    stats.update(0, 0, 64, empty.astype({"valid": bool}), np.zeros(0, np.int64), {"drawn": 64, "rejected": {"r": 64}})
    assert stats.counts()["rejected"] == {"r": 64} and stats.counts()["accepted"] == 0 and not stats.blocks


def _chunk_adder(stats, size, rng):
    """``add(c)``: chunk ``c`` of ``size`` random rows of x and y into ``stats``; returns them."""

    def add(c):
        ids = np.arange(c * size, (c + 1) * size, dtype=np.int64)
        rows = {"case_id": ids, "x": rng.normal(size=size), "y": rng.normal(size=size), "valid": np.ones(size, bool)}
        stats.update(c, c * size, (c + 1) * size, rows, ids, {"drawn": size, "rejected": {}})
        return rows

    return add


def test_a_shard_holds_only_the_blocks_since_its_last_save_and_recovers_them_from_a_duplicate(tmp_path):
    """After a save a shard's statistics drop the moments of the blocks it filed (memory flat in n): the
    next save links their files, and the generation's moments are those of every row, bit for bit. When
    a duplicate job of the shard removed the generation it saved last, the blocks come back from the
    duplicate's; when no generation holds them the save is refused by name, writing nothing wrong."""
    from spinup_mc.montecarlo.statfiles import load, save
    from spinup_mc.montecarlo.statistics import BLOCK, RunStatistics

    name, size, n = "shard-00000-of-00001", 2 * BLOCK, 12 * BLOCK
    stats, reference = RunStatistics(("x", "y"), [], 1e-3, 0, n), RunStatistics(("x", "y"), [], 1e-3, 0, n)
    add, rng = _chunk_adder(stats, size, np.random.default_rng(5)), np.random.default_rng(5)
    copy = _chunk_adder(reference, size, rng)

    def saved_moments():
        (gen,) = generations(tmp_path)[name]
        return load(gen).moments().pack()

    for c in range(3):
        add(c), copy(c)
        save(tmp_path, name, stats, {})
        assert not stats.blocks and stats.filed == set(range(2 * (c + 1)))
    with pytest.raises(RuntimeError, match="dropped the blocks"):
        stats.moments()
    assert np.array_equal(saved_moments(), reference.moments().pack())
    ours = stats.saved_in
    duplicate = ours.with_name(f"{name}.g{999:06d}")  # a duplicate job's newer generation, which removed ours
    shutil.copytree(ours, duplicate)
    shutil.rmtree(ours)
    add(3), copy(3)
    save(tmp_path, name, stats, {})
    assert not stats.blocks and np.array_equal(saved_moments(), reference.moments().pack())
    shutil.rmtree(stats.saved_in)  # gone, and no other generation holds the blocks
    add(4)
    with pytest.raises(RuntimeError, match="removed by another job of this shard, with the moments of 8 blocks"):
        save(tmp_path, name, stats, {})
    assert not generations(tmp_path).get(name)
