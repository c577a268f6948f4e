"""Matplotlib on demand: a third of a second to import, so only a command that draws a figure pays."""


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (figures to files, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt
