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
    MARKER, _directory_lock, _marker_of, atomic_dir, atomic_write, check_output_dir, mark, marker_kind,
    owns_file, record_file, sha256, staged_file, staging_dir, swap_into_place, written_by_project)
from orchestrator.files.ownership import (  # noqa: F401
    OWNER, _process_dir, _read, claim, identity, owned_stale, private_temporary, private_tmpdir,
    remove_stale, remove_stale_tmp)
