"""The text of docs/paper.md (its block ``paper``), written by the validation next to its figures and,
when they are the committed ones in results/paper, into the page itself."""

import numpy as np

from .accuracy import markdown
from .regions import valid_fraction

FIGURE_DIR = "results/paper"  # the committed figures
FIGURE_LINKS = f"../{FIGURE_DIR}"  # relative to docs/, where the page lives


def section(table, maps, figures, error_level):
    """Markdown: how to regenerate, the accuracy table with the paper beside it, Fig. 7, all figures."""
    val = dict(zip(table["quantity"], table["max_rel_error"]))
    pct = lambda q: f"{100 * val[q]:.2g} %"  # noqa: E731
    share = {p: valid_fraction(maps, p, error_level) for p in ("exp_u_sphere", "exp_u_body", "longuski")}
    on_line = np.abs(maps["thetas"]) < 1e-9
    line_err = (
        f" On theta = 0 itself exp(U) is exact: its error there, {maps['exp_u_body'][on_line].max():.0e} rad, "
        "is the truth's tolerance."
        if on_line.any()
        else ""
    )
    differ = "\n".join(
        f'- `{r.quantity}`: {100 * r.max_rel_error:.2g} % against "{r.paper_statement}". '
        + (r.note if r.note.startswith("Differs") else r.note.split(". ")[0] + ".")
        for r in table.itertuples()
        if np.isfinite(r.paper_value)
    )
    images = "\n".join(f"![{name[:-4]}]({FIGURE_LINKS}/{name})" for name in figures)
    return f"""Regenerate everything below (figures, `accuracy.csv`, `accuracy.md`, this text) with

```bash
python pipelines/validate.py            # or: make validate   (full resolution, writes {FIGURE_DIR}/)
python pipelines/validate.py resolution=low out_dir=/tmp/paper   # quick smoke run elsewhere
```

The configuration is `conf/validate.yaml` (its own primary Hydra config; `resolution=low` takes 200
time samples, a 4-point validity grid and the sequence plans whose coast is at most `longest_coast`, 2000 s).
The case is Table 1
(`spinup_mc.galileo.GALILEO`, t_f = {maps["t_f"]:.1f} s). Time histories come from the numerical truth
(diffrax, rtol 1e-10), eq. (5), Bodewadt's symmetric solution with I_T = sqrt(Ix Iy) (eq. 15) and
eqs. (68)-(70).

## Accuracy against the paper's statements

Relative error = the largest absolute error over the maneuver / the largest absolute value of the
quantity (phi_z: / its final value; H direction: angle between the two H_N / the largest angle of
H_N from H_N(0); spin axis: angle between the two body z axes / their largest tilt). The column
"closed form vs own model" compares each formula with a DOP853 integration of the approximate model
it solves (eq. 4, small angles 67; the symmetric body for Bodewadt): it shows that all of the error
is the approximation, none the evaluation.

{markdown(table)}
Where the paper gives a number (`paper_value` in the CSV is our numeric reading of its words):

{differ}

## Bodewadt's attitude solution and its regions of validity

`spinup_mc.model.bodewadt` implements A = A0 exp(U) (eqs. 16-20) with exp(U) by eq. (65)-(66), the rate
solutions and integrals of Bodewadt's Cases 1-4 (eqs. 29-37, 42-46, 51 with eq. 5, 58-60), the
conditions (38), (47)-(48), (52)-(53), (61)-(63) and the commutation residual |w x int w| (eq. 25);
`spinup_mc.model.dcm_truth` integrates A' = A W with Euler's equations as its reference. exp(U) is exact
only where w keeps its direction. Over the plane of Fig. 7 (pure spin w0 = wz0 z, torque tilted by
theta from it), the attitude error is below {error_level:g} rad on {share["exp_u_sphere"]:.0%} of the
grid for the Case 4 sphere, {share["exp_u_body"]:.0%} for exp(U) on the Galileo body even with the
exact rates, and {share["longuski"]:.0%} for Longuski's eqs. (5), (68)-(70).{line_err} For the Galileo
case itself the spin axis of exp(U) is off by {pct("spin_axis_exp_u")} of the tilt, that of eqs.
(68)-(70) by {pct("spin_axis_eq68_70")}.

## Figures

{images}
"""


def sequence_section(table_md: str) -> str:
    """Markdown: the closed form chained through maneuver sequences against the truth (``sequence``)."""
    return f"""
## Beyond the paper: maneuver sequences

The closed form chained through a spin-up, a coast and a despin (`sm.Sequence`; `_validate/sequence.py`),
against the numerical truth integrated phase by phase, at every phase end (`sequence_accuracy.csv`). Without
the spin's second-order terms (eq. 4 as it stands) the spin-up ends 4.2e-5 rad/s fast, the spin phase
drifts through the coast and the despin's body-fixed torque is turned the wrong way; with them
(`spinup_mc/model/spin.py`) every phase end keeps the single burn's accuracy.

{table_md}
"""
