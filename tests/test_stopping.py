"""stopping.rule=decided: the confidence spent over the looks (coverage by simulation against the naive
rule), precision targets against the standard error on a normal toy, a decided run against the fixed
run of the cases it stopped at (every retention mode), a resume from a killed look, a sweep."""

import json

import numpy as np
import pandas as pd
import pytest
import scipy.stats
import yaml
from conftest import plan_and_run
from test_pipeline import _plain
from test_scale import _cli, _run

from spinup_mc.analysis import allocation, stopping
from spinup_mc.analysis.requirements import Requirement
from spinup_mc.montecarlo import looks
from spinup_mc.montecarlo.aggregation import aggregate_sweep
from spinup_mc.montecarlo.chunks import run_cases
from spinup_mc.montecarlo.statfiles import load_run
from spinup_mc.montecarlo.statistics import RunStatistics
from spinup_mc.settings import RunSettings, StoppingSettings, load_settings


def _first_decided(counts, sizes, req, n_looks):
    """The verdict at the first decided look of each simulated run (the last look's if none is)."""
    verdicts = np.empty(counts.shape, object)
    for k, n in enumerate(sizes):
        values, inverse = np.unique(counts[:, k], return_inverse=True)
        table = np.array([stopping.look_verdict(n, int(v), req, n_looks) for v in values], object)
        verdicts[:, k] = table[inverse]
    decided = verdicts != "undecided"
    first = np.where(decided.any(axis=1), decided.argmax(axis=1), len(sizes) - 1)
    return verdicts[np.arange(len(counts)), first]


def test_spent_confidence_keeps_wrong_verdicts_within_the_error_and_the_naive_rule_does_not():
    req = Requirement("r", "x", "max", 0.0, probability=0.99, confidence=0.9)
    sizes = stopping.look_sizes(1000, 64000, 500)
    assert sizes == (1000, 2000, 4000, 8000, 16000, 32000, 64000)
    runs, alpha = 20000, 1 - req.confidence
    rng = np.random.default_rng(11)
    # a Bernoulli stream at exactly the required probability: every pass and every fail is wrong
    steps = rng.binomial(np.diff((0,) + sizes), 1 - req.probability, size=(runs, len(sizes)))
    counts = np.cumsum(steps, axis=1)
    se = np.sqrt(alpha * (1 - alpha) / runs)
    spent = _first_decided(counts, sizes, req, len(sizes))
    naive = _first_decided(counts, sizes, req, 1)  # the full confidence at every look
    assert np.mean(spent == "pass") <= alpha + 3 * se and np.mean(spent == "fail") <= alpha + 3 * se
    assert np.mean(naive == "pass") > alpha + 3 * se  # the test tells the two rules apart
    # one look is a fixed run: its error is the stated one, from scipy's binomial
    lower = scipy.stats.beta.ppf(alpha, 1000 - counts[:, 0], counts[:, 0] + 1)
    assert np.array_equal(_first_decided(counts[:, :1], sizes[:1], req, 1) == "pass", lower >= req.probability)


def test_looks_end_on_chunks_and_each_spends_its_share():
    assert stopping.look_sizes(10000, 100000, 16384) == (16384, 32768, 65536, 100000)
    assert stopping.look_sizes(10000, 10000, 16384) == (10000,)
    c = stopping.spent_confidence(0.95, 4)
    assert np.isclose(4 * (1 - c), 0.05)
    req = Requirement("r", "x", "max", 0.0, 0.9973, 0.95)
    for n, v in ((20000, 20), (40000, 60), (65536, 100)):
        lower = scipy.stats.beta.ppf(1 - c, n - v, v + 1)
        upper = scipy.stats.beta.ppf(c, n - v + 1, v)
        expected = "pass" if lower >= 0.9973 else "fail" if upper < 0.9973 else "undecided"
        assert stopping.look_verdict(n, v, req, 4) == expected


def _normal_toy(tmp_path, precision, mean=10.0, n_samples=131072, chunk=4096, seed=5):
    """A decided loop over chunks of normal values (no kernel): ``(stopping record, values)``."""
    s = RunSettings(n_samples, 0, chunk, stopping=StoppingSettings("decided", chunk, precision))
    x = np.random.default_rng(seed).normal(mean, 1.0, n_samples)
    always = Requirement("always", "x", "max", 1e9, 0.5, 0.5)
    stats = RunStatistics(("x",), [always], 1e-3, 0, n_samples)

    def compute(n_chunks):
        for c in range(len(stats.chunks), n_chunks):
            pos = np.arange(c * chunk, min((c + 1) * chunk, n_samples))
            rows = {"case_id": pos, "x": x[pos], "valid": np.ones(len(pos), bool)}
            stats.update(c, pos[0], pos[-1] + 1, rows, pos, {"drawn": len(pos), "rejected": {}})
        return stats

    tmp_path.mkdir()
    return looks.run_looks(s, compute, tmp_path)[0], x


def test_precision_stops_where_the_standard_error_meets_the_target(tmp_path):
    sizes = stopping.look_sizes(4096, 131072, 4096)
    target = 1 / np.sqrt(2 * (6000 - 1))  # the std's relative se: met between 4096 and 8192 cases
    record, x = _normal_toy(tmp_path / "std", stopping.parse_precision({"x.std": target}, ["x"]))
    expected = next(k for k, n in enumerate(sizes) if 1 / np.sqrt(2 * (n - 1)) < target)
    assert record["stop"]["look"] == expected == 1 and record["stop"]["reason"] == "decided"
    # the formula is the sample std's spread over replicates of the stopping size
    n = record["stop"]["n"]
    replicates = np.random.default_rng(2).normal(0, 1, (600, n)).std(axis=1, ddof=1)
    assert record["evaluated"][-1]["precision"]["x.std"] == pytest.approx(replicates.std(ddof=1), rel=0.1)
    # a percentile: its asymptotic se sqrt(p (1 - p) / n) / f(x_p), over the value, met between two looks
    p, mean = 0.975, 10.0
    scale = np.sqrt(p * (1 - p)) / scipy.stats.norm.pdf(scipy.stats.norm.ppf(p)) / (mean + scipy.stats.norm.ppf(p))
    target = scale / np.sqrt(16384 * np.sqrt(2))  # the geometric middle of the looks at 16384 and 32768
    record, _ = _normal_toy(tmp_path / "p", stopping.parse_precision({"x.p97.5": target}, ["x"]), mean)
    assert record["stop"]["n"] == next(n for n in sizes if scale / np.sqrt(n) < target) == 32768
    assert [e["imprecise"] for e in record["evaluated"]][:-1] == [["x.p97.5"]] * (len(record["evaluated"]) - 1)


@pytest.mark.parametrize(
    "overrides, message",
    [
        (("stopping.n_min=400",), r"stopping.n_min: 400 is above n_samples \(300\)"),
        (("+stopping.precision={h_angel.std:0.01}",), r"stopping.precision.h_angel.std: unknown variable"),
        (("+stopping.precision={h_angle.sd:0.01}",), r"stopping.precision.h_angle.sd: unknown statistic 'sd'"),
        (
            ("+stopping.precision={h_angle.std:0}",),
            r"h_angle.std: the target must be a positive",
        ),
        (("requirements=none",), r"stopping.rule: decided stops when every requirement is decided"),
        (("shard.count=2",), r"stopping.rule: decided runs in one job \(shard.count=1\)"),
    ],
)
def test_bad_stopping_input_is_named_before_any_case_runs(overrides, message):
    with pytest.raises(ValueError, match=message):
        load_settings(_plain("experiment=ci_smoke", "stopping.rule=decided", "stopping.n_min=100", *overrides))


def test_the_cli_names_a_bad_n_min():
    proc = _cli(
        "pipelines/run_mc.py", "experiment=ci_smoke", "stopping.rule=decided", "stopping.n_min=1000", check=False
    )
    assert proc.returncode != 0 and "stopping.n_min: 1000 is above n_samples (300)" in proc.stderr


def test_a_fixed_run_keeps_its_identity():
    fixed = load_settings(_plain("experiment=ci_smoke"))
    assert "stopping" not in fixed.config_yaml and fixed.run.looks == (300,)
    assert (
        "stopping"
        in load_settings(_plain("experiment=ci_smoke", "stopping.rule=decided", "stopping.n_min=100")).config_yaml
    )


# ---- the job: 8192 cases in chunks of 1024, looks at 1024, 2048, 4096 and 8192 ----------------------------
SMALL = ("experiment=ci_smoke", "chunk_size=1024", "analysis.linear=false", "analysis.sobol.n_base=0")
N, LOOKS = 8192, (1024, 2048, 4096, 8192)
DECIDED = (f"n_samples={N}", "stopping.rule=decided", "stopping.n_min=1000")


def _req(threshold):
    return f"requirements.entries=[{{name:h,variable:h_angle,max:{threshold!r},probability:0.9,confidence:0.9}}]"


@pytest.fixture(scope="module")
def thresholds(tmp_path_factory):
    """From a fixed run of every case: a threshold decided at the first look and one at the third,
    by the verdicts of the case values at each look (violations counted by case id)."""
    run = tmp_path_factory.mktemp("pilot") / "run"
    _run(run, *SMALL, f"n_samples={N}", "truth_check.n_cases=0", _req(1.0))
    cases = pd.read_parquet(run / "cases").sort_values("case_id")
    ids, h = cases.case_id.to_numpy(), cases.h_angle.to_numpy()

    def first_look(t):
        req = Requirement("h", "h_angle", "max", t, 0.9, 0.9)
        verdicts = [stopping.look_verdict(int((ids < n).sum()), int((h[ids < n] > t).sum()), req, 4) for n in LOOKS]
        return next((k for k, v in enumerate(verdicts) if v != "undecided"), None)

    candidates = np.quantile(h, np.linspace(0.8, 0.95, 301))
    late = next(float(t) for t in candidates if first_look(t) == 2)
    never = next(float(t) for t in candidates if first_look(t) is None)
    early = float(np.quantile(h, 0.999))
    assert first_look(early) == 0
    return {"early": early, "late": late, "never": never}


def _files(run):
    return sorted(p.name for p in run.iterdir() if p.suffix in (".parquet", ".csv"))


def assert_same_but_verdicts(decided, fixed):
    """Every aggregate file byte for byte but requirements.parquet; the rows (parts) equal; the verdicts'
    counts equal, at the spent confidence."""
    assert _files(decided) == _files(fixed)
    for name in _files(fixed):
        if name != "requirements.parquet":
            assert (decided / name).read_bytes() == (fixed / name).read_bytes(), name
    if (fixed / "cases").exists():
        pd.testing.assert_frame_equal(pd.read_parquet(decided / "cases"), pd.read_parquet(fixed / "cases"))
    got, ref = pd.read_parquet(decided / "requirements.parquet"), pd.read_parquet(fixed / "requirements.parquet")
    assert list(got.columns[: len(ref.columns)]) == list(ref.columns)
    same = ["name", "threshold", "confidence", "n", "n_violations", "p_hat"]
    pd.testing.assert_frame_equal(got[same], ref[same])
    c = 1 - (1 - 0.9) / len(LOOKS)
    assert (got.confidence_at_look == c).all()
    s, n = got.n - got.n_violations, got.n
    assert np.allclose(got.p_lower, scipy.stats.beta.ppf(1 - c, s, n - s + 1), rtol=1e-9)


@pytest.fixture(scope="module")
def late(tmp_path_factory, thresholds):
    run = tmp_path_factory.mktemp("late") / "run"
    _run(run, *SMALL, *DECIDED, _req(thresholds["late"]))
    return run


def test_a_decided_run_is_the_fixed_run_of_the_cases_it_stopped_at(tmp_path, late):
    record = json.loads((late / "stopping.json").read_text())
    assert record["looks"] == list(LOOKS) and record["stop"] == {
        "look": 2,
        "n": 4096,
        "n_chunks": 4,
        "reason": "decided",
    }
    assert [e["verdicts"]["h"] for e in record["evaluated"]] == [
        "undecided",
        "undecided",
        record["evaluated"][2]["verdicts"]["h"],
    ]
    assert sorted(p.name for p in (late / "cases").iterdir()) == [f"part-0000{c}.parquet" for c in range(4)]
    fixed = tmp_path / "fixed"
    _run(fixed, *SMALL, "n_samples=4096", _req(_threshold(late)))
    assert_same_but_verdicts(late, fixed)
    req = pd.read_parquet(late / "requirements.parquet").iloc[0]
    assert req.look == 2 and req.n_at_look == 4096 and req.verdict != "undecided"
    assert "Stopped at look 2 (4,096 cases)" in (late / "report.md").read_text()


def _threshold(run):
    return float(pd.read_parquet(run / "requirements.parquet").threshold.iloc[0])


@pytest.mark.parametrize("rows", ["sample", "none"])
def test_every_retention_mode_stops_as_the_fixed_run(tmp_path, thresholds, rows):
    mode = (f"retention.rows={rows}", "retention.sample_size=300", "truth_check.n_cases=8")
    _run(tmp_path / "decided", *SMALL, *mode, *DECIDED, _req(thresholds["early"]))
    assert json.loads((tmp_path / "decided" / "stopping.json").read_text())["stop"]["n"] == 1024
    _run(tmp_path / "fixed", *SMALL, *mode, "n_samples=1024", _req(thresholds["early"]))
    assert_same_but_verdicts(tmp_path / "decided", tmp_path / "fixed")
    kept = load_run(tmp_path / "decided")[0].kept_rows()
    assert kept.position.equals(load_run(tmp_path / "fixed")[0].kept_rows().position)


def test_a_killed_look_resumes_from_the_last_complete_one(tmp_path, monkeypatch, late):
    real = looks.run_cases

    def killed(*args, chunks, **kwargs):  # dies inside look 2, after its first chunk
        real(*args, chunks=range(min(len(chunks), 3)), **kwargs)
        if len(chunks) > 3:
            raise KeyboardInterrupt("killed")
        return real(*args, chunks=chunks, **kwargs)

    monkeypatch.setattr(looks, "run_cases", killed)
    run = tmp_path / "run"
    with pytest.raises(KeyboardInterrupt):
        _run(run, *SMALL, *DECIDED, _req(_threshold(late)))
    record = json.loads((run / "stopping.json").read_text())
    assert [e["look"] for e in record["evaluated"]] == [0, 1] and "stop" not in record
    assert sorted(load_run(run)[0].chunks) == [0, 1, 2]
    monkeypatch.setattr(looks, "run_cases", real)
    _run(run, *SMALL, *DECIDED, _req(_threshold(late)))
    for name in _files(late):
        assert (run / name).read_bytes() == (late / name).read_bytes(), name
    assert json.loads((run / "stopping.json").read_text()) == json.loads((late / "stopping.json").read_text())


def test_a_run_that_stays_undecided_says_so_with_n_needed(tmp_path, thresholds):
    _run(tmp_path / "run", *SMALL, *DECIDED, "truth_check.n_cases=0", _req(thresholds["never"]))
    stop = json.loads((tmp_path / "run" / "stopping.json").read_text())["stop"]
    assert stop == {"look": 3, "n": N, "n_chunks": 8, "reason": "n_samples"}
    req = pd.read_parquet(tmp_path / "run" / "requirements.parquet").iloc[0]
    assert req.verdict == "undecided" and req.look == 3
    report = (tmp_path / "run" / "report.md").read_text()
    assert f"**Reached n_samples (8,192 cases) undecided** (h n_needed {req.n_needed})" in report


def test_a_sweep_spends_cases_only_where_the_margin_is_thin(tmp_path, thresholds, late):
    sweep = tmp_path / "sweep"
    for job, t in (("0", thresholds["early"]), ("1", _threshold(late))):
        (sweep / job / ".hydra").mkdir(parents=True)
        (sweep / job / ".hydra" / "overrides.yaml").write_text(yaml.safe_dump([f"+threshold={t!r}"]))
        _run(sweep / job, *SMALL, *DECIDED, _req(t))
    frame = aggregate_sweep(sweep).set_index("job")
    stops = {job: json.loads((sweep / job / "stopping.json").read_text())["stop"] for job in ("0", "1")}
    assert stops["0"]["look"] == 0 and stops["1"]["look"] == 2
    for job in ("0", "1"):
        accepted = load_run(sweep / job)[0].counts()["accepted"]
        assert frame.loc[job, "n"] == accepted and frame.loc[job, "n_cases"] == stops[job]["n"]
        assert frame.loc[job, "look"] == stops[job]["look"]


def test_an_allocation_stops_each_evaluation_when_decided():
    plan, _ = plan_and_run(_plain("uncertainty=none", "+uncertainty.dispersions.Mx={dist:normal,scale:0.2}"))
    x0 = plan.nominal_dict["Mx"]
    model = lambda v: {"h_angle": (v["Mx"] - x0) / 0.2}  # noqa: E731  y(f) = f y(1) on common random numbers
    req = Requirement("y", "h_angle", "max", 3.0, 0.99, 0.9)
    run = RunSettings(n_samples=16384, seed=3, chunk_size=1024, stopping=StoppingSettings("decided", 1024))
    result = allocation.allocate(plan, [req], [["Mx"]], run, model=model, rtol=1e-2)
    y1 = model(allocation.sample(plan, run.seed, np.arange(run.n_samples)))["h_angle"]
    c = 1 - 0.1 / len(run.looks)

    def stop(factor):  # the first look decided by the Clopper-Pearson bounds of scipy's beta
        for n in run.looks:
            s = int(np.sum(factor * y1[:n] <= req.threshold))
            lower, upper = scipy.stats.beta.ppf(1 - c, s, n - s + 1), scipy.stats.beta.ppf(c, s + 1, n - s)
            if lower >= req.probability or upper < req.probability:
                return n
        return n

    ev = result.evaluations
    assert [stop(f) for f in ev.factor] == ev.n.tolist() and len(set(ev.n)) > 1
    assert result.table.cases.iloc[0] == ev.n.sum() < len(ev) * run.n_samples


def test_a_resumed_fixed_run_keeps_the_truth_rows_of_the_chunks_it_computes_after(tmp_path):
    smoke = ("experiment=ci_smoke", "chunk_size=64", "analysis.linear=false", "analysis.sobol.n_base=0")
    _run(tmp_path / "whole", *smoke)
    cfg = _plain(*smoke)
    plan, s = plan_and_run(cfg)
    run_cases(plan, s, tmp_path / "resumed", load_settings(cfg).config_yaml, progress=False, chunks=[0, 1])
    _run(tmp_path / "resumed", *smoke)  # resumes chunks 2 to 4
    whole, resumed = (pd.read_parquet(tmp_path / d / "truth_check.parquet") for d in ("whole", "resumed"))
    assert len(whole) == 16 and whole.case_id.max() >= 128  # truth cases in the resumed chunks too
    assert (tmp_path / "resumed" / "truth_check.parquet").read_bytes() == (
        tmp_path / "whole" / "truth_check.parquet"
    ).read_bytes()
