"""The model and its evaluation, pure JAX and NumPy: Longuski's closed form (eqs. 5, 68-70) with its
Fresnel and Faddeeva functions, the spin to second order (``spin``), the torque-free coast, a
maneuver as a sequence of phases (``sequence``: its columns and per-phase layouts), each phase in
its own frame (``frames``: the rotation carried across phases), the 3-1-2 attitude and H outputs,
where a maneuver points H (``pointing``: its target, ``h_error`` and ``precession``), a pulse train's
errors drawn for each pulse (``noise``),
the mass properties (``inertia``: products of inertia, each case's principal axes and the maps
between them and the body frame), Bodewadt's symmetric solution, the numerical truths (diffrax),
the column names and the validity rules of the inputs.

Owns the physics and nothing else: no I/O, no configs. Imports nothing else of the package.
"""
