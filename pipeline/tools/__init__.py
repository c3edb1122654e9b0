"""Developer tools of the project (not stages): :mod:`.stage_deps` (code deps of the DVC stages, import cycles)."""
