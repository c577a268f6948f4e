# Allocation of tolerances: `python pipelines/allocate.py` (the Monte Carlo's config groups and keys; for each
# group, the largest factor on its dispersion scales with every requirement `pass`, on common random numbers).
#   python pipelines/allocate.py n_samples=100000
#   python pipelines/allocate.py 'allocate.groups=[[Mx,My],[all]]' requirements=galileo_pointing
defaults:
  - config
  - _self_

n_samples: 100000
allocate:
  groups: [[Mx, My], [wx0, wy0], [Ix, Iy, Iz], [all]]
  rtol: 0.01
  scale_low: 0.01
  scale_high: 100.0

hydra:
  run:
    dir: outputs/allocate/${now:%Y-%m-%d}/${now:%H-%M-%S}
