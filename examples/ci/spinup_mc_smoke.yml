# A CI smoke run of spinup_mc, gated on its verdicts (GitHub Actions; copy to .github/workflows/).
# The job fails (exit status 3) when a requirement's verdict is `fail`: `gate=undecided` would also fail it
# on an undecided verdict. The compilation cache directory is kept between runs, so a runner pays for
# its cases, not for XLA: a restored cache skips tracing and compiling alike (docs/monte-carlo.md).
name: spinup_mc smoke
on: [push, pull_request]

jobs:
  smoke:
    runs-on: ubuntu-latest
    env:
      JAX_CACHE: ${{ github.workspace }}/.jax_cache
    steps:
      - uses: actions/checkout@v4
      - uses: actions/setup-python@v5
        with:
          python-version: "3.11"
          cache: pip
      - name: Restore the compilation cache
        uses: actions/cache@v4
        with:
          path: .jax_cache
          # a new entry when the package or its pins change; the newest older one is restored meanwhile
          # (its programs of unchanged kernels still hit)
          key: spinup-mc-xla-${{ runner.os }}-${{ hashFiles('pyproject.toml', 'spinup_mc/**/*.py') }}
          restore-keys: spinup-mc-xla-${{ runner.os }}-
      - run: make setup
      - name: Smoke run, gated on the verdicts
        run: >-
          .venv/bin/python pipelines/run_mc.py experiment=ci_smoke gate=fail
          compilation_cache.dir=$JAX_CACHE hydra.run.dir=outputs/smoke
      - uses: actions/upload-artifact@v4
        if: always()
        with:
          name: smoke-run
          path: outputs/smoke
