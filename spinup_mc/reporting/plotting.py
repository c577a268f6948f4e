"""Matplotlib on demand: a third of a second to import, so only a command that draws a figure pays."""


def pyplot():
    """``matplotlib.pyplot`` on the Agg backend (figures to files, no display)."""
    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    return plt


def figure(size, ncols=1, margins=(0.75, 0.5, 0.15, 0.35), gap=None):
    """``(plt, fig, axes)``: ``ncols`` panels on a figure of ``size`` (in), its ``margins`` (left, bottom,
    right, top) and the ``gap`` between panels (default: the left margin) set in inches. Fixed margins,
    not ``tight_layout``: that draws the figure once more to measure its labels, and was half of a
    report's time in figures."""
    plt = pyplot()
    (width, height), (left, bottom, right, top) = size, margins
    gap = left if gap is None else gap
    fig, axes = plt.subplots(1, ncols, figsize=size)
    fig.subplots_adjust(
        left=left / width,
        bottom=bottom / height,
        right=1 - right / width,
        top=1 - top / height,
        wspace=gap * ncols / (width - left - right - (ncols - 1) * gap),  # the gap over a panel's width
    )
    return plt, fig, axes
