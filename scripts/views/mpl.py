"""Figures without pyplot: drawing one changes nothing in the process that asks for it (a
user's notebook keeps its backend, its rcParams and its figure registry). ``plt`` offers
the few pyplot names our figures use, on ``matplotlib.figure.Figure`` objects that
savefig renders by the file's format."""
from __future__ import annotations

import contextlib

# PDF and SVG text stays text (TrueType in PDF, <text> in SVG), for this figure's save only
TEXT_FONTS = {"svg.fonttype": "none", "pdf.fonttype": 42}


class _Plt:
    @staticmethod
    def subplots(*args, figsize=None, **kwargs):
        from matplotlib.figure import Figure
        fig = Figure(figsize=figsize)
        return fig, fig.subplots(*args, **kwargs)

    @staticmethod
    def Circle(*args, **kwargs):          # noqa: N802 (pyplot's name)
        from matplotlib.patches import Circle
        return Circle(*args, **kwargs)

    @staticmethod
    def close(fig) -> None:
        """Nothing to close: no figure is registered anywhere."""

    @property
    def rcParams(self):                   # noqa: N802 (pyplot's name): read, never written
        import matplotlib
        return matplotlib.rcParams


plt = _Plt()


@contextlib.contextmanager
def text_fonts():
    import matplotlib
    with matplotlib.rc_context(TEXT_FONTS):
        yield
