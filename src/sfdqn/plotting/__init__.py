"""Every figure in the book. The only part of the package that imports matplotlib.

One submodule per group of chapters: ``pipeline`` (chapters 1-2), ``world`` (chapter 3),
``behaviour`` (chapter 4), ``learning`` (chapters 5-6), ``closed_loop`` (chapters 7, 8 and 10). Each
function takes data the package computed and returns a ``matplotlib.figure.Figure``.

Figures are drawn at most :data:`PAGE_WIDTH` inches wide, the width of the book's text column at
the notebooks' 100 dpi, so that they are shown at their own size and their text, no smaller than
:data:`FONT_SIZE` - 1 points, stays legible; panels that do not fit side by side at that width
are stacked.
"""

#: Width of the book's text column, inches at 100 dpi (about 690 px).
PAGE_WIDTH = 6.9
#: Base font size of the figures' text, points; nothing is drawn smaller than one point less.
FONT_SIZE = 10
