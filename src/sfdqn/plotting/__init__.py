"""Every figure in the book. The only part of the package that imports matplotlib.

One submodule per group of chapters: ``pipeline`` (chapters 1-2), ``world`` (chapter 3),
``behaviour`` (chapter 4), ``learning`` (chapters 5-6), ``closed_loop`` (chapters 7-8). Each
function takes data the package computed and returns a ``matplotlib.figure.Figure``.
"""
