"""Column names shared by the API, the kernels and the pipeline outputs."""

import numpy as np

REQUIRED_INPUTS = ("Ix", "Iy", "Iz", "Mx", "My", "Mz", "wx0", "wy0", "wz0", "t_f")
OPTIONAL_INPUTS = ("phi_x0", "phi_y0", "phi_z0")  # default 0
INPUTS = REQUIRED_INPUTS + OPTIONAL_INPUTS
# Mass properties (``inertia``): the products of inertia in the body frame, or the principal axes'
# tilts from it; and the output of either, the angle between the principal and body z axes (rad).
PRODUCTS = ("Ixy", "Ixz", "Iyz")
TILTS = ("principal_tilt_x", "principal_tilt_y")
PRINCIPAL_TILT = "principal_tilt"
STATE = ("wx", "wy", "wz", "phi_x", "phi_y", "phi_z")
MOMENTUM = ("hx", "hy", "hz", "h_angle", "nutation")
OUTPUTS = STATE + MOMENTUM
# a maneuver with a target (``pointing``): H from the target and from the nominal start H (rad)
POINTING = ("h_error", "precession")
# phi_xy_max: largest |phi_x|, |phi_y| over the checkpoints (rad); asymmetry: |Ix - Iy| / (Ix + Iy);
# spin_through_zero: wz changes sign during the maneuver; valid: inside the validity limits.
VALIDITY = ("phi_xy_max", "asymmetry", "spin_through_zero", "valid")
KERNEL_METHODS = ("analytic", "numerical", "bodewadt")  # what kernels.propagate evaluates
METHODS = KERNEL_METHODS + ("auto",)  # auto: analytic, numerical where outside the validity limits
METHOD_USED = "method_used"  # column: the method that produced each row


def method_used(n: int, method: str) -> np.ndarray:
    """A ``METHOD_USED`` column of ``n`` rows of ``method`` (object strings, as the parts store them;
    filled in place: ``np.full`` of an object costs ten times as much, 90 ns a row)."""
    column = np.empty(n, dtype=object)
    column[:] = method
    return column
