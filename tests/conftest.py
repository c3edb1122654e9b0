"""Suite-wide settings.

The frequency-response memo (:mod:`pipeline.io.response_cache`) goes to a folder of this test session, not the
user's ``~/.cache/gla-pipeline/responses``: the tests' synthetic systems would only fill it. A folder the caller
chose (``GLA_RESPONSE_CACHE_DIR``) is kept. Subprocesses (stages run by the tests) inherit the setting.
"""

from __future__ import annotations

import os
import tempfile

if "GLA_RESPONSE_CACHE_DIR" not in os.environ:
    os.environ["GLA_RESPONSE_CACHE_DIR"] = tempfile.mkdtemp(prefix="gla-test-responses-")
