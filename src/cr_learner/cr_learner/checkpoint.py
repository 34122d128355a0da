"""Save and load the whole learner state in a portable file, without pickle.

Format (version 2): an ``.npz`` archive (``np.savez``, loaded with ``allow_pickle=False``) with
exactly these members:

* ``theta``  float64 (n_features, n_actions): the weights of eq (1)
* ``traces`` float64 (n_features, 9): the eligibility traces of eq (5)
* ``visits`` int64 (grids, k_beta, k_beta): n(s) of eq (7)
* ``meta``   a 0-d unicode string holding JSON: format name and version, the LearnerConfig,
  seed and experiment (the address of the learner's random draws), the learner's record
  (``cr_learner.sarsa.STATE_DTYPE``: the transition and option in progress, the search, the
  counters of its draws, the trial's books), a SHA-256 digest of the arrays, and ``extra``:
  what the node keeps with the agent (the learner node: the books of the last ended trial).

The file is written to a temporary file in the same directory and moved into place with
``os.replace``, so a crash never leaves a half-written checkpoint under the final name. Any
file that cannot be read back into exactly this layout raises :class:`CheckpointError`.
Python's json writes floats with ``repr``, so every float survives the round trip exactly and
a loaded agent continues bit-identically.
"""
from __future__ import annotations

import hashlib
import json
import os
import tempfile
import zipfile
from typing import Optional, Union

import numpy as np

from .agent import Agent
from .config import LearnerConfig

FORMAT = 'cr_learner.checkpoint'
VERSION = 2
_ARRAYS = ('theta', 'traces', 'visits')
_DTYPES = {'theta': np.float64, 'traces': np.float64, 'visits': np.int64}

PathLike = Union[str, 'os.PathLike[str]']


class CheckpointError(ValueError):
    """A checkpoint file is corrupt, truncated, of another version or does not match."""


def _digest(arrays: dict[str, np.ndarray]) -> str:
    h = hashlib.sha256()
    for name in _ARRAYS:
        a = np.ascontiguousarray(arrays[name], dtype=_DTYPES[name])
        h.update(f'{name}:{a.dtype.str}:{a.shape}:'.encode())
        h.update(a.tobytes())
    return h.hexdigest()


def save(agent: Agent, path: PathLike, extra: Optional[dict] = None) -> None:
    """Write ``agent``'s whole state (and the JSON-able ``extra``) to ``path`` atomically."""
    state = agent.get_state()
    arrays = {name: np.ascontiguousarray(state.pop(name), dtype=_DTYPES[name]) for name in _ARRAYS}
    meta = {'format': FORMAT, 'version': VERSION, 'config': agent.config.to_dict(),
            'seed': agent.seed, 'experiment': agent.experiment, 'digest': _digest(arrays),
            'state': state, 'extra': dict(extra or {})}
    text = json.dumps(meta, allow_nan=False, sort_keys=True)
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', suffix='.tmp',
                               dir=directory)
    try:
        with os.fdopen(fd, 'wb') as f:
            np.savez(f, meta=np.array(text), **arrays)
            f.flush()
            os.fsync(f.fileno())
        os.replace(tmp, path)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def load(path: PathLike, config: Optional[LearnerConfig] = None) -> Agent:
    """Rebuild the saved agent; with ``config`` given, the file's config must equal it.

    Raises CheckpointError for a missing member, an unreadable, truncated or corrupt file,
    another format or version, a config or shape mismatch, or an inconsistent state.
    """
    try:
        with np.load(os.fspath(path), allow_pickle=False) as archive:
            members = set(archive.files)
            expected = set(_ARRAYS) | {'meta'}
            if members != expected:
                raise CheckpointError(f'{path}: members {sorted(members)}, expected '
                                      f'{sorted(expected)}')
            arrays = {name: archive[name] for name in _ARRAYS}
            meta_array = archive['meta']
    except (CheckpointError, FileNotFoundError):
        raise
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise CheckpointError(f'{path}: not a readable checkpoint: {exc}') from exc

    if meta_array.shape != () or meta_array.dtype.kind != 'U':
        raise CheckpointError(f'{path}: meta is not a JSON string')
    try:
        meta = json.loads(str(meta_array))
    except ValueError as exc:
        raise CheckpointError(f'{path}: meta is not valid JSON: {exc}') from exc
    if not isinstance(meta, dict) or meta.get('format') != FORMAT:
        raise CheckpointError(f'{path}: not a {FORMAT} file')
    if meta.get('version') != VERSION:
        raise CheckpointError(f'{path}: format version {meta.get("version")!r}, this code '
                              f'reads version {VERSION}')
    for name in _ARRAYS:
        if arrays[name].dtype != _DTYPES[name]:
            raise CheckpointError(f'{path}: {name} has dtype {arrays[name].dtype}, '
                                  f'expected {np.dtype(_DTYPES[name])}')
    if meta.get('digest') != _digest(arrays):
        raise CheckpointError(f'{path}: the arrays do not match their recorded digest')
    try:
        saved_config = LearnerConfig.from_dict(meta['config'])
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f'{path}: invalid config: {exc}') from exc
    if config is not None and saved_config != config:
        raise CheckpointError(f'{path}: saved config {saved_config} differs from the '
                              f'expected {config}')
    try:
        agent = Agent(saved_config, meta['seed'], meta['experiment'])
        state = dict(meta['state'])
        state.update(arrays)
        agent.set_state(state)
    except (KeyError, TypeError, ValueError) as exc:
        raise CheckpointError(f'{path}: state does not fit the config: {exc}') from exc
    return agent


def load_extra(path: PathLike) -> dict:
    """The ``extra`` a checkpoint was saved with ({} if none); CheckpointError if unreadable."""
    try:
        with np.load(os.fspath(path), allow_pickle=False) as archive:
            meta = json.loads(str(archive['meta']))
    except (OSError, EOFError, ValueError, KeyError, zipfile.BadZipFile) as exc:
        raise CheckpointError(f'{path}: not a readable checkpoint: {exc}') from exc
    extra = meta.get('extra') if isinstance(meta, dict) else None
    return extra if isinstance(extra, dict) else {}
