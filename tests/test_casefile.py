"""Cases from a file: same rows as the library, row-named errors before any work, sha256 identity."""

import numpy as np
import pandas as pd
import pyarrow.parquet as pq
import pytest
from conftest import plan_and_run
from test_pipeline import _plain

import spinup_mc as sm
from spinup_mc.galileo import GALILEO
from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.propagation import segments

N = 40


def _file_cases(seed=0):
    """Galileo-like cases; Iy, Iz, Mz, wx0, wy0 and the angles left out (the nominal fills them)."""
    rng = np.random.default_rng(seed)
    return pd.DataFrame(
        {
            "case_id": rng.permutation(N) * 3 + 5,
            "Ix": GALILEO["Ix"] * (1 + 0.01 * rng.standard_normal(N)),
            "Mx": GALILEO["Mx"] + 0.2 * rng.standard_normal(N),
            "My": GALILEO["My"] + 0.2 * rng.standard_normal(N),
            "wz0": GALILEO["wz0"] + 3e-3 * rng.standard_normal(N),
            "t_f": GALILEO["t_f"] + 0.5 * rng.standard_normal(N),
        }
    )


def _write(frame, path):
    if path.suffix == ".csv":
        frame.to_csv(path, index=False)
    else:
        frame.to_parquet(path, index=False)
    return path


def _settings(path, *overrides):
    return plan_and_run(
        _plain(
            "experiment=ci_smoke",
            "truth_check.n_cases=0",
            "uncertainty=from_file",
            f"uncertainty.path={path}",
            *overrides,
        )
    )


@pytest.mark.parametrize("suffix", [".parquet", ".csv"])
def test_file_cases_give_the_library_rows(tmp_path, suffix):
    frame = _file_cases()
    path = _write(frame, tmp_path / f"cases{suffix}")
    plan, s = _settings(path, "chunk_size=16")
    assert s.n_samples == N and s.cases.sha256 and dict(s.cases.filled)["Iz"] == GALILEO["Iz"]
    run_cases(plan, s, tmp_path / "run", "cfg", progress=False)
    parts = sorted((tmp_path / "run" / "cases").glob("*.parquet"))
    assert len(parts) == 3  # rows [0, 16), [16, 32), [32, 40)
    assert pq.read_schema(parts[0]).metadata[b"spinup_mc.cases_sha256"].decode() == s.cases.sha256
    got = pd.concat([pd.read_parquet(p) for p in parts], ignore_index=True)
    assert got.case_id.tolist() == frame.case_id.tolist()  # file order, the file's ids
    inputs = {k: frame[k].to_numpy() if k in frame else np.full(N, GALILEO.get(k, 0.0)) for k in sm.INPUTS}
    ref = sm.final_state(inputs)
    for k in sm.INPUTS:
        np.testing.assert_array_equal(got[k], inputs[k])
    np.testing.assert_allclose(
        got[list(sm.OUTPUTS)].to_numpy(), ref[list(sm.OUTPUTS)].to_numpy(), rtol=1e-12, atol=1e-15
    )


@pytest.mark.parametrize(
    "edit, suffix, message",
    [
        (
            lambda f: f.assign(Ix=f.Ix.where(f.index != 7, -1.0)),
            ".parquet",
            r"row 7, column Ix: inertia must be > 0 \(value -1.0\)",
        ),
        (
            lambda f: f.assign(case_id=f.case_id.where(f.index != 12, f.case_id[3])),
            ".parquet",
            r"row 12, column case_id: duplicate id \(also in row 3\)",
        ),
        (
            lambda f: f.assign(case_id=f.case_id.where(f.index != 4, -2)),
            ".csv",
            r"row 4, column case_id: must be a non-negative integer",
        ),
        (lambda f: f.assign(Mz_typo=1.0), ".csv", r"column Mz_typo: unknown column"),
        (
            lambda f: f.assign(My=f.My.astype(object).where(f.index != 9, "abc")),
            ".csv",
            r"row 9, column My: must be a number \(value 'abc'\)",
        ),
        (lambda f: f.assign(wz0=f.wz0.where(f.index != 30, np.nan)), ".parquet", r"row 30, column wz0: missing value"),
        (lambda f: f.assign(t_f=f.t_f.where(f.index != 2, 0.0)), ".csv", r"row 2, column t_f: must be > 0"),
    ],
)
def test_bad_rows_are_named_before_any_propagation(tmp_path, edit, suffix, message):
    path = _write(edit(_file_cases()), tmp_path / f"bad{suffix}")
    before = segments.built()
    with pytest.raises(ValueError, match=message):
        _settings(path)
    assert segments.built() == before


def test_a_changed_file_in_the_same_run_dir_is_refused(tmp_path):
    path = _write(_file_cases(), tmp_path / "cases.parquet")
    plan, s = _settings(path, "chunk_size=64")
    run_cases(plan, s, tmp_path / "run", "cfg", progress=False)
    run_cases(plan, s, tmp_path / "run", "cfg", progress=False)  # the same file resumes (nothing to do)
    _write(_file_cases(seed=1), path)
    plan, s = _settings(path, "chunk_size=64")
    with pytest.raises(ValueError, match="holds a run of a different cases file"):
        run_cases(plan, s, tmp_path / "run", "cfg", progress=False)
