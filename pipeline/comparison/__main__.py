"""``python -m pipeline.comparison``: the ``controllers`` stage (:mod:`pipeline.comparison.stage`)."""

from pipeline.comparison.stage import main

main()
