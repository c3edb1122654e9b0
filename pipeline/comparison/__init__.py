"""Every controller side by side (stage ``controllers``): the SAC policies and the model-based baselines through
the same scenarios with the same seeds -- linearised checks, the verify stage's scenarios on the verification
plant, the virtual wind tunnel -- in one table (``metrics/controllers.json``, ``data/controllers/table.nc``),
overlay figures and one MLflow run per controller. The stage is :mod:`pipeline.comparison.stage`
(``python -m pipeline.comparison``).
"""
