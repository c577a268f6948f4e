"""The analysis step of the Monte Carlo job: config, plan-time errors, outputs, re-aggregation."""

import json
import sys
from pathlib import Path

import numpy as np
import pandas as pd
import pytest
from conftest import plan_and_run
from hydra import compose, initialize_config_dir
from hydra.errors import ConfigCompositionException
from omegaconf import OmegaConf
from omegaconf.errors import ConfigKeyError, ValidationError

from spinup_mc.analysis import budget, requirements, sobol
from spinup_mc.analysis.linear import LinearCovariance
from spinup_mc.dispersions import sampling
from spinup_mc.montecarlo import aggregation
from spinup_mc.montecarlo.aggregation import aggregate_run
from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.propagation import segments

ROOT = Path(__file__).resolve().parents[1]
sys.path.insert(0, str(ROOT / "pipelines"))
from _run_mc.schema import register  # noqa: E402

register()
ENTRY = "{name:a,variable:h_angle,max:0.006,probability:0.9973,confidence:0.95}"


def _compose(*overrides):
    with initialize_config_dir(config_dir=str(ROOT / "conf"), version_base="1.3"):
        return compose(config_name="config", overrides=list(overrides))


def test_default_run_verifies_galileo_pointing_with_linear_and_sobol():
    cfg = _compose()
    assert cfg.requirements.name == "galileo_pointing"
    assert [e.variable for e in cfg.requirements.entries] == ["h_angle", "nutation", "wz"]
    assert cfg.analysis.linear is True and cfg.analysis.sobol.n_base == 4096
    assert _compose("requirements=none").requirements.entries == []


@pytest.mark.parametrize(
    "override",
    [
        f"requirements.entries=[{ENTRY[:-1]},maxx:1}}]",
        "requirements.entries=[{name:a,variable:h_angle,max:big,probability:0.9,confidence:0.9}]",
        "analysis.sobol.nbase=8",
        "analysis.linear=maybe",
    ],
)
def test_typos_and_wrong_types_fail_at_compose(override):
    with pytest.raises((ConfigCompositionException, ConfigKeyError, ValidationError)):
        _compose(override)


@pytest.mark.parametrize(
    "override, message",
    [
        (f"requirements.entries=[{ENTRY[:-1]},min:1}}]", r"requirements.entries\[0\]: needs exactly one of"),
        ("requirements.entries=[{name:a,variable:h_angle,probability:0.9,confidence:0.9}]", "got neither"),
        (f"requirements.entries=[{ENTRY.replace('0.9973', '1.5')}]", r"entries\[0\].probability: must be in \(0, 1\)"),
        (f"requirements.entries=[{ENTRY.replace('h_angle', 'pointing')}]", r"entries\[0\].variable: unknown variable"),
        (f"requirements.entries=[{ENTRY},{ENTRY}]", r"entries\[1\].name: 'a' is used twice"),
        ("analysis.sobol.n_base=1000", r"analysis.sobol.n_base: must be 0 \(off\) or a power of 2"),
        ("analysis.linear_tolerance=2", r"analysis.linear_tolerance: must be in \(0, 1\)"),
    ],
)
def test_bad_requirements_and_analysis_options_fail_at_plan_time(override, message):
    plain = OmegaConf.to_container(_compose(override), resolve=True)
    before = segments.built(), sampling._draw.cache_size()
    with pytest.raises(ValueError, match=message):
        plan_and_run(plain)
    assert (segments.built(), sampling._draw.cache_size()) == before


def test_smoke_run_writes_verdicts_budget_linear_covariance_and_sobol(tmp_path):
    out = tmp_path / "run"
    plain = OmegaConf.to_container(_compose("experiment=ci_smoke", "truth_check.n_cases=0"), resolve=True)
    plain.pop("progress")
    plan, settings = plan_and_run(plain)
    run_cases(plan, settings, out, OmegaConf.to_yaml(OmegaConf.create(plain)), progress=False)
    aggregate_run(out)  # reads the requirements and analysis options from the stored config
    req = pd.read_parquet(out / "requirements.parquet")
    assert list(req.columns) == list(requirements.COLUMNS) and list(req.name) == [
        "h_direction",
        "nutation",
        "final_spin",
    ]
    cases = pd.read_parquet(out / "cases")
    h = req.set_index("name").loc["h_direction"]
    assert h.n == 300 and h.n_violations == int((cases.h_angle > 6e-3).sum())
    assert h.verdict == "undecided" and np.isnan(h.tolerance_bound)  # 300 cases cannot show 99.73 %
    summary = pd.read_parquet(out / "summary.parquet").set_index("variable")
    assert summary.loc["hy", "std_linear"] > 0 and np.isnan(summary.loc["Mx", "std_linear"])
    lin = pd.read_parquet(out / "linear_covariance.parquet")
    assert list(lin.columns) == ["variable_1", "variable_2", "covariance", "correlation"] and len(lin) == 121
    b = pd.read_parquet(out / "budget.parquet")
    assert list(b.columns) == list(budget.COLUMNS)
    methods = b.groupby("variable").method.first()
    ratio = summary.std_linear / summary["std"]
    for name in ("wx", "h_angle", "hy", "wz"):  # linear where it holds, Sobol where it does not
        assert methods[name] == ("linear" if 0.9 <= ratio[name] <= 1.1 else "sobol"), name
    assert methods["wx"] == "sobol" and methods["wz"] == "linear"
    sob = pd.read_parquet(out / "sobol.parquet")
    assert list(sob.columns) == list(sobol.COLUMNS) and "Ix,Iy,Iz" in set(sob.source)
    report = (out / "report.md").read_text()
    for heading in (
        "## Requirements",
        "## Linear covariance against Monte Carlo",
        "## Error budget",
        "## Sobol indices",
        "does **not** hold for",
    ):
        assert heading in report
    assert (out / "budget.png").exists()
    # re-aggregation re-creates every analysis output from the run's stored config, identically
    saved = {
        n: pd.read_parquet(out / n)
        for n in (
            "requirements.parquet",
            "budget.parquet",
            "sobol.parquet",
            "linear_covariance.parquet",
            "summary.parquet",
        )
    }
    for name in saved:
        (out / name).unlink()
    aggregate_run(out)
    for name, frame in saved.items():
        pd.testing.assert_frame_equal(pd.read_parquet(out / name), frame)
    # a second aggregation reads sobol.parquet back instead of propagating its cases again; a file
    # from another config or code (its key differs) is computed again
    sobol_bytes = (out / "sobol.parquet").read_bytes()
    before = segments.built()
    assert "when the run was aggregated first" not in (out / "report.md").read_text()
    aggregate_run(out)
    assert (out / "sobol.parquet").read_bytes() == sobol_bytes
    assert "when the run was aggregated first" in (out / "report.md").read_text()
    record = json.loads((out / "sobol.json").read_text())
    (out / "sobol.json").write_text(json.dumps({**record, "key": "another config or code"}))
    pd.read_parquet(out / "sobol.parquet").assign(S1=0.0).to_parquet(out / "sobol.parquet", index=False)
    aggregate_run(out)
    assert (out / "sobol.parquet").read_bytes() == sobol_bytes
    assert segments.built() == before  # the same kernels, as the run's
    _the_nominal_and_the_linear_covariance_are_recalled_as_sobol_is(out, plan)


def _the_nominal_and_the_linear_covariance_are_recalled_as_sobol_is(out, plan):
    """``nominal.json`` and ``linear_covariance.json`` (``settings.memo``): a record of this config and
    code is taken as it stands (a changed value shows), one of another key is computed again."""
    held = json.loads((out / "nominal.json").read_text())
    assert held["nominal"] == plan.nominal_dict  # the run's own solve (its timed t_f), bit for bit
    for key, t_f in ((held["key"], 100.0), ("another config or code", plan.nominal_dict["t_f"])):
        (out / "nominal.json").write_text(
            json.dumps({**held, "key": key, "nominal": {**held["nominal"], "t_f": 100.0}})
        )
        aggregation._SETTINGS.clear()
        assert aggregation.run_settings(out).plan.nominal_dict["t_f"] == t_f
    assert json.loads((out / "nominal.json").read_text()) == held  # solved again, and kept

    std = pd.read_parquet(out / "summary.parquet").set_index("variable")["std_linear"]
    record = json.loads((out / "linear_covariance.json").read_text())
    body = {k: v for k, v in record.items() if k != "key"}
    assert json.dumps(LinearCovariance.from_record(body).record()) == json.dumps(body)  # exact round trip
    for key, factor in ((record["key"], 4.0), ("another config or code", 1.0)):
        quadrupled = (4 * np.array(record["covariance"])).tolist()
        (out / "linear_covariance.json").write_text(json.dumps({**record, "key": key, "covariance": quadrupled}))
        aggregate_run(out)
        again = pd.read_parquet(out / "summary.parquet").set_index("variable")["std_linear"]
        np.testing.assert_array_equal(again.to_numpy(), std.to_numpy() * np.sqrt(factor))
    assert json.loads((out / "linear_covariance.json").read_text()) == record
