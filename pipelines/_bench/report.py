"""The benchmark's figure and ``summary.md`` (Markdown tables of the CSVs)."""

import numpy as np
import pandas as pd

from spinup_mc.reporting.plotting import pyplot

from . import endtoend


def _cell(v):
    if isinstance(v, (float, np.floating)):
        if not np.isfinite(v):
            return "" if np.isnan(v) else str(v)
        return f"{v:,.0f}" if abs(v) >= 1000 else f"{v:.3g}"
    return str(v)


def markdown(frame: pd.DataFrame, columns):
    cols = [c for c in columns if c in frame]
    lines = ["| " + " | ".join(cols) + " |", "|" + "---|" * len(cols)]
    lines += ["| " + " | ".join(_cell(v) for v in row) + " |" for row in frame[cols].itertuples(index=False)]
    return "\n".join(lines)


COLUMNS = {
    "throughput": [
        "api",
        "checkpoints",
        "n",
        "status",
        "cases_per_s",
        "cases_per_s_best",
        "steady_s",
        "compile_s",
        "compile_aot_s",
        "repeats",
        "peak_rss_mb",
        "note",
    ],
    "accuracy": [
        "method",
        "rtol",
        "n_cases",
        "cases_per_s",
        "cases_per_s_best",
        "speedup_vs_diffrax",
        "compile_s",
        "max_h_direction_err_rad",
        "max_phi_x_err_rad",
    ],
    "revolutions": [
        "revolutions",
        "t_f_nominal_s",
        "n",
        "cases_per_s",
        "cases_per_s_best",
        "steady_s",
        "cost_ratio",
        "compile_s",
    ],
    "revolution_accuracy": ["revolutions", "case", "t_f_s", "rel_err", "ref_convergence"],
    "memory": ["section", "peak_rss_mb", "seconds"],
    "montecarlo": [
        "n_samples",
        "chunk_size",
        "wall_s",
        "cases_per_s_end_to_end",
        "cases_per_s_reported",
        "compile_s_reported",
        "kernel_cases_per_s",
        "reported_vs_kernel",
        "peak_rss_mb",
        "rss_ratio",
    ],
    "regimes": ["regime", "n", "core_cases", "layouts", "cases_per_s", "cases_per_s_best", "vs_galileo"],
    "compile": ["process", "n", "first_s", "steady_s", "compile_s", "jacobian_first_s", "jacobian_steady_s"],
    "profile": ["variant", "n", "cases_per_s", "share_of_whole", "flops_per_case", "transcendentals_per_case"],
    "endtoend": endtoend.COLUMNS,
    "retention": [
        "n_samples",
        "rows",
        "launcher",
        "wall_s",
        "loop_cases_per_s",
        "kernel_cases_per_s",
        "loop_vs_kernel",
        "peak_rss_mb",
        "bytes_on_disk",
        "bytes_rows",
        "bytes_statistics",
        "aggregate_s",
        "aggregate_peak_rss_mb",
    ],
    "sequences": [
        "variant",
        "phases",
        "n",
        "layouts",
        "outputs",
        "cases_per_s",
        "cases_per_s_best",
        "us_per_case_best",
        "cpu_us_per_case",
        "kernel_cpu_us_per_case",
        "layouts_cpu_us_per_case",
        "vs_single",
        "compile_s",
        "repeats",
        "flops_per_case",
        "transcendentals_per_case",
        "ratio",
        "ratio_kernel",
        "ratio_wall_rounds",
        "ratio_wall_best",
        "target",
        "meets",
    ],
    "retention_extrapolation": [
        "rows",
        "n_cases",
        "workers",
        "bytes_on_disk",
        "run_wall_s",
        "aggregate_s",
        "from_runs",
    ],
    "auto": ["set", "n_cases", "truth_cases", "truth_fraction", "repeats", "analytic_s", "auto_s", "auto_cost"],
    "evaluation": ["component", "count", "domain", "max_rel_error", "within_budget", "chosen", "reference"],
    "cold": ["what", "wall_s", "compile_s", "second_s", "programs", "warnings", "stages"],
    "pulses": [
        "pulses",
        "noise",
        "cases",
        "first_s",
        "cases_per_s",
        "us_per_pulse_case",
        "programs",
        "valid",
        "precession_rad",
        "h_error_over_allowance",
    ],
}


def figure(tables, path, dpi):
    panels = [name for name in ("throughput", "revolutions", "montecarlo") if name in tables]
    if not panels:
        return False
    plt = pyplot()
    fig, axes = plt.subplots(1, len(panels), figsize=(5.2 * len(panels), 4.2), squeeze=False)
    for ax, name in zip(axes[0], panels):
        PLOTS[name](ax, tables[name])
        ax.grid(True, which="both", alpha=0.3)
    fig.tight_layout()
    fig.savefig(path, dpi=dpi)
    plt.close(fig)
    return True


def _throughput(ax, t):
    ok = t[t.status == "ok"]
    for (api, ck), g in ok.groupby(["api", "checkpoints"], sort=False):
        ax.loglog(g.n, g.cases_per_s, "o-", label=f"{api}, checkpoints={ck}")
    ax.set(xlabel="cases per call N", ylabel="cases / s (steady)", title="Analytic throughput")
    ax.legend(fontsize=8)


def _revolutions(ax, t):
    ax.semilogx(t.revolutions, 1e6 * t.steady_s / t.n, "o-")
    for r in t.itertuples():
        ax.annotate(
            f"x{r.cost_ratio:.2f}",
            (r.revolutions, 1e6 * r.steady_s / r.n),
            fontsize=8,
            textcoords="offset points",
            xytext=(0, 6),
        )
    ax.set(
        xlabel="spin revolutions of the maneuver",
        ylabel="microseconds per case",
        ylim=(0, 1.2e6 * (t.steady_s / t.n).max()),
        title=f"Cost against revolutions (N = {int(t.n.iloc[0]):,})",
    )


def _montecarlo(ax, t):
    ax.semilogx(t.n_samples, t.peak_rss_mb, "o-", color="C0")
    ax.set(xlabel="n_samples", ylim=(0, None), title="Monte Carlo end to end")
    ax.set_ylabel("child peak RSS (MB), circles", color="C0")
    twin = ax.twinx()
    twin.semilogx(t.n_samples, t.wall_s, "s--", color="C1")
    twin.set_ylabel("wall time (s), squares", color="C1")
    twin.set_ylim(0, None)


PLOTS = {"throughput": _throughput, "revolutions": _revolutions, "montecarlo": _montecarlo}


TITLES = {
    "throughput": "1. Analytic throughput and compile time (Galileo-like cases)",
    "accuracy": "2. Speed at known accuracy: analytic, diffrax, scipy (errors against diffrax at the truth rtol)",
    "revolutions": "3. Cost against spin revolutions (array kernel)",
    "revolution_accuracy": "3b. phi_x + i phi_y against a brute-force converged evaluation",
    "memory": "4. Peak RSS of the benchmark process",
    "montecarlo": "5. Monte Carlo end to end (`pipelines/run_mc.py`, child process; kernel: `final_state` on "
    "as many Galileo-like cases in this process)",
    "regimes": "6. `sm.final_state` in every regime (same run; vs_galileo: the rate over the Galileo row's)",
    "compile": "7. First `final_state` and Jacobian (`sm.analysis.linear.jacobian`) calls of a fresh process: "
    "compile with no, a cold and a warm persistent cache",
    "profile": "8. Where a Galileo case's time goes (`sm.propagate`, one part replaced by a trivial stand-in; "
    "share_of_whole: the time that part adds; flops and transcendentals per case from XLA's cost analysis of "
    "the lowered kernel, its loops unrolled, before fusion, its 128-case step divided by 128)",
    "retention": "9. Statistics at any scale: `run_mc.py` keeping every row, a sample or none, then `aggregate.py` "
    "(child processes; loop: the chunk loop's cases/s after compilation; kernel: `final_state` in this process)",
    "endtoend": "10. What a user waits for, against the targets: `run_mc.py` on its defaults (truth check, linear "
    "covariance, Sobol) and at n_samples=N (`e2e_samples`), `aggregate.py` on that run and on a "
    "`retention.rows=none` run (its peak RSS against a `rows=none` run of N: `rss_vs_smaller`), and "
    "`import spinup_mc` against `import jax` (new processes on a warm persistent "
    f"cache of their own but the first; imports: median of {endtoend.IMPORT_REPEATS}; kernel: `final_state` in "
    "this process, the mean of its rates just before and just after the run; `<stage>_s`: `run.json`'s timings, "
    "recorded_wall_s: the recording's own wall time, without the process's start-up)",
    "retention_extrapolation": "9b. Extrapolated from section 9: 1e9 cases on 100 workers (the slope between "
    "the two largest runs of each mode)",
    "sequences": "11. Maneuver sequences through `propagate_columns` (Galileo-like cases; coast at 1.047 rad/s; "
    "steady calls round robin in one process; vs_single from the best calls; each ratio computed within each "
    "round, the median kept: ratio from the process CPU time (judged against the target), ratio_kernel from the "
    "CPU time of the compiled program alone, ratio_wall_rounds from the wall time, ratio_wall_best from each "
    "variant's best call; cpu_us_per_case: median CPU time (kernel: the program alone; layouts: the host-side "
    "layout search); flops and "
    "transcendentals per case from XLA's cost analysis of each compiled program)",
    "auto": "12. Cost of `method=auto` against `method=analytic`: `run_cases` seconds in this process (warm "
    "kernels; median of `repeats` alternated runs after a warm-up each); wide: wx0 and wy0 dispersed so that "
    "about 10 % of the cases leave the validity limits and take the numerical truth",
    "evaluation": "13. The evaluation budget (1e-10 relative): each special function and series of the closed "
    "form at each count of terms, nodes or points, its largest error over its whole domain against an "
    "evaluation exact to rounding (`pipelines/_bench/evaluation.py`); chosen: the kernel's count",
    "cold": "14. What a fresh machine waits for: each row a fresh process with an empty cache (`XDG_CACHE_HOME` "
    "at an empty directory; the warm rows in the cache of the row before): wall_s, compile_s from run.json's "
    "`timings`; the maneuvers through `sm.final_state` without the persistent cache (wall_s their first call, "
    "second_s the next, programs: segment programs built); the suite's programs: executables in its cache",
    "pulses": "15. Pulse trains as one phase (`sequence.Train`; Galileo-like bodies at 0.33 rad/s, 1.5 s pulses of "
    "4 N m): first_s the first `sm.final_state` call of a fresh process with an empty cache, "
    "cases_per_s the median of the next three (cases_per_s_best the fastest), programs: segment programs built; "
    "h_error_over_allowance: the closed form's H "
    "direction against the numerical truth through the same gates, worst of `n_pulse_truth`; noise: each pulse's "
    "own width, thrust and trigger errors too (`model.noise`, the example's scales)",
}


def _findings(tables):
    """One-line readings of the tables (no thresholds: speed is measured, never asserted)."""
    out = []
    mc = tables.get("montecarlo")
    acc = tables.get("accuracy")
    if acc is not None:
        a = acc[acc.method == "analytic"].iloc[0]
        out.append(
            f"Analytic vs diffrax (rtol {acc.loc[acc.method == 'diffrax', 'rtol'].iloc[0]:g}) on the same "
            f"{int(a.n_cases)} cases: {a.speedup_vs_diffrax:,.0f}x."
        )
        thr = tables.get("throughput")
        api = thr[(thr.status == "ok") & (thr.api == "final_state")] if thr is not None else []
        if len(api):  # like for like: final_state with its default checkpoints, as diffrax ran
            big = api.sort_values("n").iloc[-1]
            rate = acc.loc[acc.method == "diffrax", "cases_per_s"].iloc[0]
            out.append(
                f"final_state analytic at N={int(big.n):,} ({big.cases_per_s:,.0f} cases/s) vs diffrax "
                f"at {int(a.n_cases)} cases: {big.cases_per_s / rate:,.0f}x."
            )
    rev = tables.get("revolutions")
    if rev is not None:
        out.append(
            f"Cost at {int(rev.revolutions.iloc[-1]):,} revolutions: {rev.cost_ratio.iloc[-1]:.2f}x the cost "
            f"at {int(rev.revolutions.iloc[0]):,}."
        )
    ra = tables.get("revolution_accuracy")
    if ra is not None:
        out.append(
            f"phi_x + i phi_y up to {int(ra.revolutions.max()):,} revolutions: largest relative error "
            f"{ra.rel_err.max():.1e} against the brute force (whose own convergence is "
            f"{ra.ref_convergence.max():.1e})."
        )
    reg = tables.get("regimes")
    if reg is not None:
        slow = reg.sort_values("vs_galileo").iloc[0]
        out.append(
            f"Slowest regime: {slow.regime}, {slow.cases_per_s:,.0f} cases/s = {slow.vs_galileo:.0%} of the "
            f"Galileo rate ({reg.cases_per_s.iloc[0]:,.0f}); the mixed batch: {reg.vs_galileo.iloc[-1]:.0%}."
        )
    if mc is not None and "reported_vs_kernel" in mc:
        big = mc.iloc[-1]
        out.append(
            f"Monte Carlo at n_samples={int(big.n_samples):,}: {big.cases_per_s_reported:,.0f} cases/s after "
            f"compilation (sample, propagate, write) = {big.reported_vs_kernel:.0%} of final_state's "
            f"{big.kernel_cases_per_s:,.0f}; {big.cases_per_s_end_to_end:,.0f} cases/s over the whole process."
        )
    comp = tables.get("compile")
    if comp is not None:
        c = comp.set_index(comp.process.str.split().str[0])
        out.append(
            f"First final_state call of a new process: {c.loc['no', 'first_s']:.1f} s without the persistent "
            f"cache, {c.loc['warm', 'first_s']:.1f} s with a warm one; the first Jacobian "
            f"{c.loc['no', 'jacobian_first_s']:.1f} s and {c.loc['warm', 'jacobian_first_s']:.1f} s."
        )
    prof = tables.get("profile")
    if prof is not None:
        parts = "; ".join(
            f"{r.variant.removeprefix('no ')}: {r.share_of_whole:.0%}" for r in prof.iloc[1:].itertuples()
        )
        whole = prof.iloc[0]
        counted = (
            f", {whole.flops_per_case:,.0f} flops and {whole.transcendentals_per_case:,.0f} transcendentals per case "
            "(XLA's cost analysis)"
            if np.isfinite(whole.flops_per_case)
            else ""
        )
        out.append(f"Galileo kernel {whole.cases_per_s:,.0f} cases/s{counted}; shares of its time: {parts}.")
    out += _endtoend_findings(tables.get("endtoend"))
    out += _retention_findings(tables.get("retention"))
    out += _sequence_findings(tables.get("sequences"))
    out += _auto_findings(tables.get("auto"))
    out += _evaluation_findings(tables.get("evaluation"))
    if mc is not None and len(mc) > 1:
        out.append(
            f"Monte Carlo peak RSS at n_samples={int(mc.n_samples.iloc[-1]):,}: {mc.rss_ratio.iloc[-1]:.2f}x "
            f"that at {int(mc.n_samples.iloc[0]):,} ({mc.peak_rss_mb.iloc[-1]:,.0f} vs "
            f"{mc.peak_rss_mb.iloc[0]:,.0f} MB)."
        )
    return out


def _evaluation_findings(ev) -> list[str]:
    if ev is None:
        return []
    chosen = ev[ev.chosen.astype(bool)]
    worst = chosen.sort_values("max_rel_error").iloc[-1]
    parts = ", ".join(f"{r.component} {r.count}" for r in chosen.itertuples())
    return [
        f"Evaluation budget 1e-10: {parts}; the largest error of a chosen count {worst.max_rel_error:.1e} "
        f"({worst.component})."
    ]


def _retention_findings(ret) -> list[str]:
    if ret is None or not len(ret):
        return []
    one = ret[ret.launcher == "one process"]
    none = one[one.rows == "none"].sort_values("n_samples")
    out = []
    if len(none):
        big, small = none.iloc[-1], none.iloc[0]
        out.append(
            f"rows=none at n_samples={int(big.n_samples):,}: {big.bytes_on_disk / 1e6:,.1f} MB on disk, "
            f"peak RSS {big.peak_rss_mb:,.0f} MB ({big.peak_rss_mb / small.peak_rss_mb:.2f}x that at "
            f"{int(small.n_samples):,}), aggregate.py {big.aggregate_s:.1f} s, chunk loop {big.loop_vs_kernel:.0%} "
            "of final_state's rate."
        )
    for mode, g in one.groupby("rows", sort=False):
        g = g.sort_values("n_samples")
        if len(g) > 1:
            a, b = g.iloc[0], g.iloc[1]
            marginal = (b.n_samples - a.n_samples) / (b.wall_s - a.wall_s)
            out.append(
                f"rows={mode}: marginal rate (T({int(b.n_samples):.0e}) - T({int(a.n_samples):.0e})) = "
                f"{marginal:,.0f} cases/s = {marginal / b.kernel_cases_per_s:.0%} of final_state's."
            )
    return out


def _endtoend_findings(e2e) -> list[str]:
    if e2e is None or not len(e2e):
        return []
    judged = []
    for r in e2e[e2e.met.notna()].itertuples():
        if np.isfinite(r.target_s):
            value = f"{r.wall_s:.2f} s (target <= {r.target_s:g} s"
        elif np.isfinite(getattr(r, "target_rss_vs_smaller", np.nan)):
            value = f"{r.rss_vs_smaller:.2f}x (target <= {r.target_rss_vs_smaller:g}x"
        else:
            value = f"{r.loop_vs_kernel:.2f}x (target >= {r.target_loop_vs_kernel:g}x"
        judged.append(f"{r.measure} ({int(r.n_samples):,} cases): {value}, {'met' if r.met else 'missed'})")
    wall = e2e.set_index("measure").wall_s
    return [
        "End to end on a warm cache: " + "; ".join(judged) + ".",
        f"import spinup_mc {wall['import spinup_mc']:.2f} s against import jax {wall['import jax']:.2f} s "
        f"(new processes, median of {endtoend.IMPORT_REPEATS}); run_mc.py on its defaults with an empty cache "
        f"{wall['run_mc.py (defaults), empty cache']:.1f} s.",
    ]


def _auto_findings(auto) -> list[str]:
    if auto is None or not len(auto):
        return []
    parts = [
        f"{r.set} ({int(r.n_cases):,} cases, {r.truth_fraction:.1%} outside the limits): {r.auto_cost:+.1%} "
        f"({r.analytic_s:.2f} s to {r.auto_s:.2f} s)"
        for r in auto.itertuples()
    ]
    return ["Cost of method=auto against analytic, run_cases: " + "; ".join(parts) + "."]


def _sequence_findings(seq) -> list[str]:
    if seq is None or "ratio" not in seq or not len(seq):
        return []
    rates, ratios = seq[seq.ratio.isna()], seq[seq.ratio.notna()]
    three, single = rates.iloc[-1], rates.iloc[0]
    parts = "; ".join(
        f"{r.variant.split(':')[0]} {r.ratio:.2f} (target {r.target}: {'met' if r.meets else 'missed'}; "
        f"kernel alone {r.ratio_kernel:.2f})"
        for r in ratios.iloc[1:].itertuples()
    )
    first = ratios.iloc[0]
    return [
        f"Sequences: {three.variant} {three.cases_per_s_best:,.0f} cases/s against the single spin-up's "
        f"{single.cases_per_s_best:,.0f} (best calls); in CPU time {first.ratio:.2f}x its rate (target "
        f"{first.target}: {'met' if first.meets else 'missed'}; wall {first.ratio_wall_rounds:.2f}, kernel alone "
        f"{first.ratio_kernel:.2f}); {parts}; "
        f"compile {three.compile_s:.1f} s (three phases) and {single.compile_s:.1f} s (single burn)."
    ]


def headline(tables, env, command) -> list[str]:
    """How to regenerate, where and when it was measured, and the findings (also docs/benchmarks.md's block)."""
    head = ", ".join(f"{k} {v}" for k, v in env.items())
    parts = [
        f"Regenerate: `{command}`",
        "",
        f"Measured: {head}.",
        "",
        *(
            [
                f"This run measured the sections {env['sections_measured']}; the other tables are from an earlier run.",
                "",
            ]
            if "sections_measured" in env
            else []
        ),
        "Speed is measured, never asserted: it varies with the machine and its load (see the load "
        "averages above; on a shared machine, compare runs made at a similar load). "
        "cases/s = N / median steady call (cases_per_s_best: the fastest call, least disturbed by "
        "other load); compile_s = first call - steady call (noisy at large N); "
        "compile_aot_s = `sm.propagate.lower(...).compile()` alone; peak_rss_mb is polled (MB).",
        "",
    ]
    return parts + [f"- {line}" for line in _findings(tables)] + [""]


def summary(tables, env, command, figure_name):
    parts = ["# spinup_mc benchmark", "", *headline(tables, env, command)]
    for name, title in TITLES.items():
        if name in tables:
            parts += [f"## {title}", "", markdown(tables[name], COLUMNS[name]), ""]
    if figure_name:
        parts += [f"![benchmark]({figure_name})", ""]
    return "\n".join(parts)
