"""Matplotlib on demand: a third of a second to import, so only a command that draws a figure pays."""


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (figures to files, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(figsize):
    """A figure of its own, no pyplot state: drawn in a thread while the main thread computes
    (one thread draws at a time: Matplotlib is not thread-safe)."""
    from matplotlib.figure import Figure

    return Figure(figsize=figsize)
