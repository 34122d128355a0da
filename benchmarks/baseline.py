"""The engine of an earlier revision, for benchmarks that compare old and new in one run.

``tree(rev)`` extracts ``src/`` of git revision ``rev`` (``git archive``) into a cache folder
under ``/tmp`` and returns it; ``env(rev)`` is an environment whose PYTHONPATH puts that
revision's ROS-free packages first, so ``python -m cr_sim.reproduce`` (say) runs the old code
with today's virtual environment. ``workspace(rev)`` is that revision's whole tree, built
(the old nodes and messages, for graph benchmarks), and ``sourced(tree, command)`` a command
that runs in it.
"""
from __future__ import annotations

import io
import os
from pathlib import Path
import subprocess
import sys
import tarfile
import tempfile

ROOT = Path(__file__).resolve().parents[1]
#: The last revision of the engine before the array core (issue 9): two Python Agent objects,
#: one World and one MatingTask per experiment.
BEFORE_ARRAY_CORE = '3130924'


def tree(rev: str = BEFORE_ARRAY_CORE) -> Path:
    sha = subprocess.check_output(['git', 'rev-parse', rev], cwd=ROOT, text=True).strip()
    out = Path(tempfile.gettempdir()) / f'cr_baseline_{sha[:12]}'
    if not (out / 'src').is_dir():
        out.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(['git', 'archive', sha, 'src'], cwd=ROOT, check=True,
                                 capture_output=True).stdout
        tmp = out / 'src.tar'
        tmp.write_bytes(archive)
        with tarfile.open(tmp) as t:
            t.extractall(out, filter='data')
        tmp.unlink()
    return out


def env(rev: str = BEFORE_ARRAY_CORE) -> dict:
    src = tree(rev) / 'src'
    packages = [str(p) for p in sorted(src.iterdir()) if (p / 'setup.py').exists()]
    e = dict(os.environ)
    e['PYTHONPATH'] = os.pathsep.join(packages + [e.get('PYTHONPATH', '')])
    e.setdefault('MPLBACKEND', 'Agg')
    return e


def workspace(rev: str) -> Path:
    """The whole tree of ``rev`` (``git archive``), built by colcon in today's environment
    (run from a shell with the virtual environment active), in a cache folder under
    ``/tmp``: a workspace whose ``install/setup.bash`` runs the old graph (its nodes,
    messages, launcher).
    """
    sha = subprocess.check_output(['git', 'rev-parse', rev], cwd=ROOT, text=True).strip()
    out = Path(tempfile.gettempdir()) / f'cr_baseline_ws_{sha[:12]}'
    if not (out / 'install' / 'setup.bash').exists():
        out.mkdir(parents=True, exist_ok=True)
        archive = subprocess.run(['git', 'archive', sha], cwd=ROOT, check=True,
                                 capture_output=True).stdout
        with tarfile.open(fileobj=io.BytesIO(archive)) as t:
            t.extractall(out, filter='data')
        build = subprocess.run(['colcon', 'build', '--symlink-install', '--base-paths', 'src'],
                               cwd=out, capture_output=True, text=True)
        if build.returncode != 0:
            raise RuntimeError(f'colcon build of {rev} failed:\n{build.stdout[-3000:]}')
        # its compiled kernels in numba's cache, as its set-up would have them: no process
        # of the old graph compiles them while it is timed
        subprocess.run(sourced(out, [sys.executable, '-m', 'cr_study.warm']), cwd=out,
                       capture_output=True, text=True)
    return out


def sourced(tree: Path, command: list[str]) -> list[str]:
    """``command`` run by bash after sourcing ``tree``'s install/setup.bash."""
    script = f'source {tree}/install/setup.bash >/dev/null && exec "$@"'
    return ['bash', '-c', script, 'bash', *command]
