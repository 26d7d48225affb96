"""Figures, snapshots and animations: the only part of fleetlight that imports matplotlib.

Every figure is drawn on a :class:`matplotlib.figure.Figure` with the Agg canvas, never through
pyplot, so nothing here opens a window or touches global plotting state. Import the submodules
(``figures``, ``snapshots``, ``animation``) where they are needed; this package imports none of
them, so that importing fleetlight stays free of matplotlib.
"""
