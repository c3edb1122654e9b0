"""Registers the gla-pipeline config schema with Hydra when DVC composes ``conf/`` (``dvc exp run``).

DVC imports the ``hydra_plugins`` modules under ``hydra.plugins_path`` (``.dvc/config``) before it composes;
importing this one stores :class:`pipeline.settings.RootConfig` in Hydra's ConfigStore, which
``conf/config.yaml`` names first in its defaults list.
"""

import sys
from pathlib import Path

try:
    import pipeline.settings as _settings
except ImportError:  # the checkout is not installed: import it from the tree this file is in
    sys.path.insert(0, str(Path(__file__).resolve().parents[4]))
    import pipeline.settings as _settings

_settings.register()
