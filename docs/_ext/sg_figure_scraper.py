"""Sphinx-Gallery scraper for matplotlib figures that pyplot does not manage.

smartbeam's figure functions build their figures with the matplotlib object
API (``matplotlib.figure.Figure``) or return python-control ``ControlPlot``
objects, so the figures are not registered with pyplot and Sphinx-Gallery's
built-in ``'matplotlib'`` scraper (which walks ``plt.get_fignums()``) does not
see them. This scraper looks for such figures among the example's global
variables after each code block and saves the ones it has not saved yet.

It runs before the built-in scraper and marks the pyplot-managed figures as
seen, so that a pyplot figure still referenced by a variable after the
built-in scraper closed it is not saved a second time.
"""

from __future__ import annotations

import weakref

from matplotlib import _pylab_helpers
from matplotlib.figure import Figure
from sphinx_gallery.scrapers import figure_rst

_SEEN: weakref.WeakSet = weakref.WeakSet()


def _as_figure(value):
    if isinstance(value, Figure):
        return value
    if type(value).__name__ == "ControlPlot":  # python-control's plot container
        figure = getattr(value, "figure", None)
        return figure if isinstance(figure, Figure) else None
    return None


def scrape_figures(block, block_vars, gallery_conf, **kwargs):
    """Save the new unmanaged figures of a code block; return their reST."""
    for manager in _pylab_helpers.Gcf.get_all_fig_managers():
        _SEEN.add(manager.canvas.figure)
    figures = []
    for value in list(block_vars["example_globals"].values()):
        fig = _as_figure(value)
        if fig is not None and fig not in _SEEN and all(fig is not f for f in figures):
            figures.append(fig)
    if not figures:
        return ""
    paths, titles = [], []
    for fig, path in zip(figures, block_vars["image_path_iterator"], strict=False):
        fig.savefig(path, **kwargs)
        _SEEN.add(fig)
        paths.append(path)
        suptitle = getattr(fig, "_suptitle", None)
        if suptitle is not None and suptitle.get_text():
            titles.append(suptitle.get_text())
    return figure_rst(paths, gallery_conf["src_dir"], ", ".join(titles))
