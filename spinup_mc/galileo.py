"""Table 1 of Longuski (1984): the Galileo spin-up case."""

GALILEO = {
    "Ix": 2985.0,
    "Iy": 2729.0,
    "Iz": 4183.0,  # kg m^2
    "Mx": -1.253,
    "My": -1.494,
    "Mz": 13.5,  # N m
    "wx0": 0.0,
    "wy0": 0.0,
    "wz0": 0.33,  # rad/s
}
GALILEO_WZ_FINAL = 1.047  # rad/s
GALILEO["t_f"] = (GALILEO_WZ_FINAL - GALILEO["wz0"]) * GALILEO["Iz"] / GALILEO["Mz"]  # ~222 s
