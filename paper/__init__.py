"""paper: the counterpart of each figure and claim of Wang et al., "Silo discharge of
mixtures of soft and rigid grains", regenerated from our engines (``clog paper``).

Data in, picture out: :mod:`paper.data` makes (and caches) the tables, :mod:`paper.figures`
draws them, :mod:`paper.claims` sets the paper's numbers beside ours, and
:mod:`paper.report` writes ``report.md`` with everything inline.
"""
