"""Whether a matplotlib figure shows data: every axes has something finite drawn."""

import numpy as np


def axes_without_data(fig):
    """Return the titles/labels of ``fig``'s axes that draw nothing finite.

    An axes shows data if one of its lines has a point with finite x and y
    that is not a vertical or horizontal marker line of its own (``axvline``
    spans the axes in axes coordinates, so it is not data), or one of its bars
    (a histogram's) has a finite non-zero height.
    """
    empty = []
    for ax in fig.axes:
        ok = False
        for line in ax.get_lines():
            if line.get_transform() is not ax.transData:
                continue  # axvline / axhline: a marker, not data
            x = np.asarray(line.get_xdata(), dtype=float)
            y = np.asarray(line.get_ydata(), dtype=float)
            if x.size and np.any(np.isfinite(x) & np.isfinite(y)):
                ok = True
        for patch in ax.patches:
            h = getattr(patch, "get_height", lambda: 0.0)()
            if np.isfinite(h) and h > 0:
                ok = True
        if not ok:
            empty.append(ax.get_ylabel() or ax.get_title() or repr(ax))
    return empty
