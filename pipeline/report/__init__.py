"""The ``report`` stage: one self-contained HTML report of a pipeline run (figures, headline metrics, config).

Modules: :mod:`.inputs` (finding figures and metrics files), :mod:`.headline` (pipeline metrics next to the
paper's published values), :mod:`.timings` (stage wall times for ``metrics/timings/pipeline.json``), :mod:`.plot_data`
(CSV exports for ``dvc plots``), :mod:`.provenance` (package versions, git commit), :mod:`.html` (rendering),
:mod:`.report` (the stage entry point).
"""
