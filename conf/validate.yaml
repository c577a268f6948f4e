# Primary config of pipelines/validate.py: reproduce Longuski (1984) Figs. 1-4 and its accuracy
# statements for the Galileo case of Table 1, and the regions of validity of Bodewadt's exp(U).
#   python pipelines/validate.py                                   # full resolution -> results/paper/
#   python pipelines/validate.py resolution=low out_dir=/tmp/paper  # smoke test
resolution: full        # full | low: picks n_times and grid from presets unless they are set
n_times: null           # samples of [0, t_f] for the time histories and the accuracy table
grid: null              # points per axis of each validity plane (odd: includes theta = 0)
longest_coast: null     # s: the sequence table takes the plans whose coast is no longer
presets:
  full: {n_times: 2001, grid: 21, longest_coast: .inf}
  low: {n_times: 200, grid: 4, longest_coast: 2000.0}  # (the 10,000 s coast's truth: most of its 23 s)
out_dir: results/paper  # relative to the repository root (not Hydra's run dir) unless absolute
dpi: 100
rtol: 1.0e-10           # relative tolerance of the numerical truths (diffrax Dopri8)
regions:
  tilt_deg: [-30.0, 30.0]        # angle between w0 (pure spin about z) and M, Galileo body
  sphere_tilt_deg: [0.0, 180.0]  # the same for Bodewadt's Case 4 sphere (I = Iz)
  torque: [0.1, 100.0]           # |M| range (N m), log-spaced
  error_level: 1.0e-3            # rad: contour drawn as the edge of the region of validity
compilation_cache:  # JAX's persistent compilation cache: kernels compiled once per machine
  enabled: true
  dir: null  # null: $XDG_CACHE_HOME/spinup_mc/jax (~/.cache/spinup_mc/jax)

hydra:
  run:
    dir: outputs/validate/${now:%Y-%m-%d_%H-%M-%S}
