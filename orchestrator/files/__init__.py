"""The base layer's file handling.

Owns :mod:`.atomic` (atomic writes, result directories and their markers) and
:mod:`.ownership` (ownership by proof of every temporary or staging directory, the
process's private temporary directory).

``orchestrator.files`` names everything both modules offer, so ``from orchestrator.files
import atomic_dir`` and ``files.owns_file(...)`` read as before the split.

May import: the base layer only (:mod:`orchestrator.bounds`, :mod:`orchestrator.errors`).
"""

import os  # noqa: F401 (files.os: the module the writes go through, as tests patch it)

from orchestrator.errors import ConfigError, OutputError  # noqa: F401
from orchestrator.files.atomic import (  # noqa: F401
    MARKER, OWNER, _directory_lock, _marker_of, _process_dir, _read, atomic_dir, atomic_write, check_output_dir,
    claim, identity, mark, marker_kind, owned_stale, owns_file, private_temporary, private_tmpdir, record_file,
    remove_stale, remove_stale_tmp, sha256, staged_file, staging_dir, swap_into_place, written_by_project)
