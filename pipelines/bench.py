"""Benchmark spinup_mc: analytic throughput, speed at known accuracy against diffrax and scipy, cost
against spin revolutions, peak RSS, the Monte Carlo pipeline end to end, the speed in every regime
(near zero spin included), the compile time with a cold and a warm persistent cache, where a
Galileo case's time goes (ablations of the kernel), runs at any scale in each retention mode, what a
user waits for end to end against the targets, maneuver sequences (spin-up, coast, despin) against
the single burn, the cost of ``method=auto`` against ``method=analytic``, and the evaluation budget
(every special function's error at each count of terms, nodes or points), and what a fresh machine
waits for (``cold``: the CI smoke runs, the defaults, sequences and many-phase maneuvers, the suite).

    python pipelines/bench.py                                # full size, writes results/bench/
    python pipelines/bench.py size=tiny out_dir=/tmp/bench   # seconds
    python pipelines/bench.py sections=[throughput]          # a subset (peak RSS is always reported)
    python pipelines/bench.py sections=[sequences] out_dir=/tmp/bench  # section 11 alone
    python pipelines/bench.py sections=[auto]                # section 12: the cost of method=auto
    python pipelines/bench.py sections=[evaluation]          # section 13: the evaluation budget
    python pipelines/bench.py sections=[cold]                # section 14: a fresh machine's waits
    python pipelines/bench.py sections=[pulses]              # section 15: pulse trains (issue 39)
"""

import logging
import os
import sys
import time
from pathlib import Path

import hydra
import jax
import pandas as pd
from hydra.core.hydra_config import HydraConfig
from omegaconf import DictConfig, OmegaConf

sys.path.insert(0, str(Path(__file__).resolve().parent))  # sibling modules, whatever the cwd
logging.getLogger("jax._src.xla_bridge").setLevel(logging.WARNING)

from _bench import report as bench_report  # noqa: E402
from _bench.accuracy import accuracy  # noqa: E402
from _bench.auto import auto_cost  # noqa: E402
from _bench.cold import cold  # noqa: E402
from _bench.endtoend import end_to_end  # noqa: E402
from _bench.evaluation import evaluation  # noqa: E402
from _bench.mc import montecarlo  # noqa: E402
from _bench.profile import profile  # noqa: E402
from _bench.pulses import pulses  # noqa: E402
from _bench.regimes import compile_cache, regime_table  # noqa: E402
from _bench.retention import extrapolation, retention  # noqa: E402
from _bench.revolutions import revolution_accuracy, revolution_cost  # noqa: E402
from _bench.sequences import sequence_table  # noqa: E402
from _bench.throughput import throughput  # noqa: E402
from _bench.timing import PeakRSS, environment, free_memory_mb, process_peak_rss_mb  # noqa: E402

from spinup_mc.reporting.markdown import write_generated  # noqa: E402

REPO = Path(__file__).resolve().parents[1]
RUNNERS = {
    "throughput": lambda s: {"throughput": pd.DataFrame(throughput(s))},
    "accuracy": lambda s: {"accuracy": accuracy(s)},
    "revolutions": lambda s: {
        "revolutions": revolution_cost(s),
        "revolution_accuracy": revolution_accuracy(s["revolutions"]),
    },
    "montecarlo": lambda s: {"montecarlo": montecarlo(REPO, s)},
    "regimes": lambda s: {"regimes": regime_table(s)},
    "compile": lambda s: {"compile": compile_cache(REPO, s)},
    "profile": lambda s: {"profile": profile(s)},
    "retention": lambda s: _retention(s),
    "endtoend": lambda s: {"endtoend": end_to_end(REPO, s)},
    "sequences": lambda s: {"sequences": sequence_table(s)},
    "auto": lambda s: {"auto": auto_cost(s)},
    "evaluation": lambda s: {"evaluation": evaluation(s)},
    "cold": lambda s: {"cold": cold(REPO, s)},
    "pulses": lambda s: {"pulses": pulses(REPO, s)},
}


def _retention(s):
    table = retention(REPO, s)
    return {"retention": table, "retention_extrapolation": extrapolation(table)}


POSITIVE = (
    "repeats",
    "n_diffrax",
    "n_scipy",
    "n_revolutions",
    "revolution_checkpoints",
    "n_regimes",
    "n_compile",
    "e2e_samples",
    "e2e_none_samples",
    "n_sequences",
    "sequence_repeats",
    "auto_samples",
    "cold_maneuvers",
    "n_pulse_cases",
    "n_pulse_truth",
)


def settings(cfg: DictConfig) -> tuple[dict, Path]:
    """Plain settings: the preset of ``cfg.size`` under the values set explicitly; the output dir."""
    plain = OmegaConf.to_container(cfg, resolve=True)
    presets = plain.pop("presets")
    if plain["size"] not in presets:
        raise ValueError(f"size: must be one of {list(presets)}, got {plain['size']!r}")
    s = {**plain, **{k: v if plain.get(k) is None else plain[k] for k, v in presets[plain["size"]].items()}}
    for key in ("n_list", "revolutions", "mc_samples", "checkpoints", "retention_samples", "retention_none_samples"):
        s[key] = sorted(int(v) for v in s[key])
    for key in ("cold_phases", "pulse_counts"):
        s[key] = sorted(int(v) for v in s[key])
    for key in POSITIVE:
        s[key] = int(s[key])
    bad = [k for k in POSITIVE if s[k] < 1] + [
        k for k in ("n_list", "revolutions", "checkpoints", "pulse_counts") if any(v < 1 for v in s[k])
    ]
    unknown = set(s["sections"]) - set(RUNNERS)
    if bad or unknown:
        raise ValueError(f"bench: values must be >= 1: {bad}; unknown sections: {sorted(unknown)}")
    s["n_scipy"] = min(s["n_scipy"], s["n_diffrax"])
    out = Path(s["out_dir"])
    return s, out if out.is_absolute() else REPO / out


def use_cpu_devices(wanted):
    """Split batches across XLA CPU devices as the pipelines do (before JAX starts its backend)."""
    if wanted is None and "xla_force_host_platform_device_count" in os.environ.get("XLA_FLAGS", ""):
        return
    jax.config.update("jax_num_cpu_devices", int(wanted or os.cpu_count() or 1))


def _earlier_tables(out: Path, measured) -> dict:
    """The tables that a run of some sections leaves from an earlier run in ``out`` (the summary and
    the benchmark page show them too, and say which sections this run measured)."""
    return {p.stem: pd.read_csv(p) for p in sorted(out.glob("*.csv")) if p.stem not in measured}


def _memory(section_peaks, free_at_start, earlier: Path):
    """Peak RSS and seconds per section; the rows of sections not measured now kept from ``earlier``."""
    rows = []
    if earlier.exists() and set(section_peaks) != set(RUNNERS):
        kept = pd.read_csv(earlier)
        rows = kept[kept.section.isin(set(RUNNERS) - set(section_peaks))].to_dict("records")
    rows += [{"section": name, "peak_rss_mb": peak, "seconds": sec} for name, (peak, sec) in section_peaks.items()]
    rows.append({"section": "whole process (ru_maxrss)", "peak_rss_mb": process_peak_rss_mb()})
    rows.append({"section": "free memory at start", "peak_rss_mb": free_at_start})
    return pd.DataFrame(rows)


@hydra.main(config_path="../conf", config_name="bench", version_base="1.3")
def main(cfg: DictConfig) -> None:
    s, out = settings(cfg)
    use_cpu_devices(s["cpu_devices"])
    out.mkdir(parents=True, exist_ok=True)
    env, free_at_start = environment(REPO), free_memory_mb()
    tables, peaks = {}, {}
    for name in RUNNERS:
        if name in s["sections"]:
            print(f"bench: section {name}", flush=True)
            start = time.perf_counter()
            with PeakRSS(interval_s=0.05) as mem:
                tables.update(RUNNERS[name](s))
            peaks[name] = (mem.peak, time.perf_counter() - start)
    tables["memory"] = _memory(peaks, free_at_start, out / "memory.csv")
    env["load_average_1min_end"] = round(os.getloadavg()[0], 2)
    for name, frame in tables.items():
        frame.to_csv(out / f"{name}.csv", index=False)
    if set(s["sections"]) != set(RUNNERS):
        env["sections_measured"] = "+".join(n for n in RUNNERS if n in s["sections"])
        tables = {**_earlier_tables(out, tables), **tables}
    has_figure = bench_report.figure(tables, out / "bench.png", s["dpi"])
    command = " ".join(["python pipelines/bench.py", *HydraConfig.get().overrides.task])
    text = bench_report.summary(tables, env, command, "bench.png" if has_figure else None)
    (out / "summary.md").write_text(text)
    if out == REPO / "results" / "bench":  # the committed figures: their page follows them
        write_generated(
            REPO / "docs" / "benchmarks.md", "bench", "\n".join(bench_report.headline(tables, env, command))
        )
    print(text)
    print(f"bench: wrote {out}")


if __name__ == "__main__":
    main()
