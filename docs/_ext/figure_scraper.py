"""A sphinx-gallery image scraper for Figures that pyplot does not manage.

The helpers of :mod:`dobc_control.plotting` return plain :class:`matplotlib.figure.Figure`
objects (nothing is shown or registered with pyplot), so sphinx-gallery's matplotlib scraper does
not see them. This scraper looks for such Figures among the example's global names after each
code block and saves every one it has not saved before.
"""

from __future__ import annotations

import weakref

from matplotlib.figure import Figure
from sphinx_gallery.scrapers import figure_rst

_saved: dict[str, weakref.WeakSet] = {}


def scrape_figures(block, block_vars, gallery_conf, **kwargs):
    """Save the example's new, unmanaged Figures and return their reST."""
    source = str(block_vars.get("src_file", ""))
    seen = _saved.setdefault(source, weakref.WeakSet())
    figures = []
    for value in list(block_vars["example_globals"].values()):
        candidates = value if isinstance(value, list | tuple) else [value]
        for item in candidates:
            if isinstance(item, Figure) and item.canvas.manager is None and item not in seen:
                seen.add(item)
                figures.append(item)
    paths = []
    for fig, path in zip(figures, block_vars["image_path_iterator"], strict=False):
        fig.savefig(path, dpi=100)
        paths.append(path)
    return figure_rst(paths, gallery_conf["src_dir"])
