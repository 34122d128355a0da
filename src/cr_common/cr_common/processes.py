"""Start installed ROS 2 executables as ``ros2 run`` does, and keep a group of them tidy.

ROS-free (no rclpy): used by the experiment launcher, the tests and ``scripts/ros2run``.

* :func:`find_executable` looks ``lib/<package>/<executable>`` up in every prefix of
  ``AMENT_PREFIX_PATH``, the way ``ros2 run`` does.
* :func:`ros_args` builds the ``--ros-args`` part of a command line.
* :class:`ProcessGroup` starts processes (each in its own session, output to a log file,
  told to end with its parent, and, with ``rt_priority``, under the real-time scheduler
  ``SCHED_FIFO``: :func:`check_rt_priority`), reports one that died, starts it again
  (:meth:`restart`, the supervisor's respawn), and stops them all: SIGINT, then SIGTERM,
  then SIGKILL.
* :func:`exit_cause` says why a process ended, in one line: its exit code or signal, and the
  last error its log shows (``No space left on device``, an invalid parameter...).
* :func:`claim_domain_id` picks a ``ROS_DOMAIN_ID`` that no other run on this machine holds
  (a lock file per id), and sets localhost-only discovery, so two runs never see each other;
  :func:`claim_domain` holds one given id, or raises :class:`DomainBusy` when another run
  holds it.

Command line, where ``ros2`` is not installed::

    python -m cr_common.processes cr_common link_check --ros-args -r __ns:=/cr1
"""
from __future__ import annotations

import ctypes
import ctypes.util
import fcntl
import os
from pathlib import Path
import re
import signal
import subprocess
import sys
import time
from typing import IO, Iterable, Mapping, Sequence


class ExecutableNotFound(LookupError):
    """No ``lib/<package>/<executable>`` under any prefix of AMENT_PREFIX_PATH."""


class DomainBusy(RuntimeError):
    """The ROS_DOMAIN_ID asked for is held by another run on this machine."""


#: The ROS_DOMAIN_IDs a run may use (DDS: 0..232 on Linux).
DOMAIN_IDS = range(0, 233)


def find_executable(package: str, executable: str) -> Path:
    """The path ``ros2 run package executable`` would start."""
    prefixes = [p for p in os.environ.get('AMENT_PREFIX_PATH', '').split(os.pathsep) if p]
    if not prefixes:
        raise ExecutableNotFound('AMENT_PREFIX_PATH is empty: source install/setup.bash first')
    for prefix in prefixes:
        candidate = Path(prefix) / 'lib' / package / executable
        if candidate.is_file() and os.access(candidate, os.X_OK):
            return candidate
    raise ExecutableNotFound(
        f'no executable {executable!r} in package {package!r} under AMENT_PREFIX_PATH '
        f'({len(prefixes)} prefixes); is the workspace built and sourced?')


def _param_value(value) -> str:
    if isinstance(value, bool):
        return 'true' if value else 'false'
    if isinstance(value, (list, tuple)):
        return '[' + ','.join(_param_value(v) for v in value) + ']'
    if isinstance(value, str):   # always a YAML string, whatever it contains (JSON, paths)
        return "'" + value.replace("'", "''") + "'"
    return repr(value)


def ros_args(namespace: str | None = None, name: str | None = None,
             params: Mapping[str, object] | None = None,
             params_files: Iterable[str | os.PathLike] = (),
             remaps: Mapping[str, str] | None = None,
             enclave: str | None = None) -> list[str]:
    """The ``--ros-args`` arguments for a namespace, node name, parameters, remappings and
    ROS enclave.
    """
    args = ['--ros-args']
    if enclave:
        args += ['--enclave', enclave]
    if namespace:
        args += ['-r', f'__ns:={namespace}']
    if name:
        args += ['-r', f'__node:={name}']
    for path in params_files:
        args += ['--params-file', str(path)]
    for key, value in (params or {}).items():
        args += ['-p', f'{key}:={_param_value(value)}']
    for src, dst in (remaps or {}).items():
        args += ['-r', f'{src}:={dst}']
    return args


def _lock(domain: int, lock_dir: str) -> IO | None:
    """The open, locked lock file of ``domain``; None when another process holds it."""
    handle = open(os.path.join(lock_dir, f'cr_ros_domain_{domain}.lock'), 'w')
    try:
        fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
    except OSError:
        handle.close()
        return None
    return handle


def parse_domain_id(domain) -> int:
    """A ROS_DOMAIN_ID (an int or its text); ValueError for one that is not (:data:`DOMAIN_IDS`:
    the DDS nodes would fail to start in it).
    """
    try:
        value = int(str(domain).strip())
    except ValueError:
        raise ValueError(f'ROS_DOMAIN_ID must be an integer in [0, 232], got {domain!r}'
                         ) from None
    if value not in DOMAIN_IDS:
        raise ValueError(f'ROS_DOMAIN_ID must be an integer in [0, 232], got {value}')
    return value


def claim_domain(domain, lock_dir: str = '/tmp') -> IO:
    """Hold the ROS_DOMAIN_ID ``domain`` (an int or its text) for this run: the open lock file.

    ValueError for an id that is not one (:func:`parse_domain_id`); DomainBusy when another run
    on this machine holds it. Sets nothing in the environment.
    """
    domain = parse_domain_id(domain)
    handle = _lock(domain, lock_dir)
    if handle is None:
        raise DomainBusy(f'ROS_DOMAIN_ID {domain} is held by another run on this machine '
                         f'({os.path.join(lock_dir, f"cr_ros_domain_{domain}.lock")}); choose '
                         'another id, or let the run pick a free one')
    return handle


def claim_domain_id(first: int = 1, last: int = 100, lock_dir: str = '/tmp') -> tuple[int, IO]:
    """Hold a ROS_DOMAIN_ID no other process on this machine holds; set it in os.environ.

    Also sets ``ROS_AUTOMATIC_DISCOVERY_RANGE=LOCALHOST``. Returns the id and the open lock
    file: the claim lasts as long as that file stays open, by default until the process ends
    (the module keeps it open: a caller that dropped it had released the claim at once, and
    a benchmark and a study then shared a domain); closing it ends the claim. Children
    inherit the environment, not the lock. An id given in ``CR_ROS_DOMAIN_ID`` is used as it
    is (:func:`claim_domain`: ValueError, DomainBusy).
    """
    forced = os.environ.get('CR_ROS_DOMAIN_ID')
    if forced:
        handle = claim_domain(forced, lock_dir)
        domain = int(forced)
    else:
        for domain in range(first, last + 1):
            handle = _lock(domain, lock_dir)
            if handle is not None:
                break
        else:
            raise DomainBusy(f'every ROS_DOMAIN_ID in [{first}, {last}] is held by another run')
    os.environ['ROS_AUTOMATIC_DISCOVERY_RANGE'] = 'LOCALHOST'
    os.environ.pop('ROS_STATIC_PEERS', None)
    os.environ['ROS_DOMAIN_ID'] = str(domain)
    _CLAIMS.append(handle)
    return domain, handle


#: The lock files of this process's claims (claim_domain_id): open until the process ends.
_CLAIMS: list = []


class _SigEvent(ctypes.Structure):
    """glibc's ``struct sigevent`` (64 bytes) with SIGEV_THREAD's function and attributes."""

    _fields_ = [('value', ctypes.c_void_p), ('signo', ctypes.c_int), ('notify', ctypes.c_int),
                ('function', ctypes.c_void_p), ('attributes', ctypes.c_void_p),
                ('_pad', ctypes.c_int * 8)]


class _TimeSpec(ctypes.Structure):
    _fields_ = [('sec', ctypes.c_long), ('nsec', ctypes.c_long)]


class _ITimerSpec(ctypes.Structure):
    _fields_ = [('interval', _TimeSpec), ('value', _TimeSpec)]


_SIGEV_THREAD, _CLOCK_MONOTONIC = 2, 1


def exit_later(seconds: float, code: int) -> None:
    """End this process with exit code ``code`` in ``seconds`` s, whatever it is doing then.

    A POSIX timer (``timer_create``, SIGEV_THREAD) calls libc's ``_exit(code)`` from a thread
    of its own: unlike a Python timer thread it needs no GIL, so it ends a process whose main
    thread hangs in a C call that holds the GIL (a middleware teardown seen to hang). Linux and
    glibc; elsewhere OSError.
    """
    libc = ctypes.CDLL(ctypes.util.find_library('c'), use_errno=True)
    event = _SigEvent(value=int(code), notify=_SIGEV_THREAD,
                      function=ctypes.cast(libc._exit, ctypes.c_void_p).value)
    timer = ctypes.c_void_p()
    if libc.timer_create(_CLOCK_MONOTONIC, ctypes.byref(event), ctypes.byref(timer)) != 0:
        raise OSError(ctypes.get_errno(), 'timer_create failed')
    whole = int(seconds)
    spec = _ITimerSpec(value=_TimeSpec(whole, int((seconds - whole) * 1e9)))
    if libc.timer_settime(timer, 0, ctypes.byref(spec), None) != 0:
        raise OSError(ctypes.get_errno(), 'timer_settime failed')


def _die_with_parent() -> None:
    """In the child, before exec: get SIGTERM when the parent dies (Linux), so a launcher that
    is killed outright leaves no orphan nodes.
    """
    try:
        import ctypes
        ctypes.CDLL('libc.so.6', use_errno=True).prctl(1, signal.SIGTERM)  # PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass


#: The environment variable that asks a node process for SCHED_FIFO at its priority, once its
#: nodes are made (cr_common.node.real_time): a group's ``rt_priority``, the launch files'.
RT_PRIORITY_ENV = 'CR_RT_PRIORITY'
#: The SCHED_FIFO priorities a group may give its processes (0: the normal scheduler).
RT_PRIORITIES = (0, 98)


def check_rt_priority(priority: int) -> None:
    """ValueError, saying why, unless this process may start processes at real-time
    ``priority`` (SCHED_FIFO; 0: the normal scheduler, always allowed): root, or an
    ``RLIMIT_RTPRIO`` of at least ``priority`` (``ulimit -r``; /etc/security/limits.conf
    ``@realtime - rtprio 98``, as the ROS 2 real-time guides set it up).
    """
    lo, hi = RT_PRIORITIES
    if isinstance(priority, bool) or not isinstance(priority, int) or not lo <= priority <= hi:
        raise ValueError(f'rt_priority must be an integer in [{lo}, {hi}], got {priority!r}')
    if priority == 0 or os.geteuid() == 0:
        return
    import resource
    soft = resource.getrlimit(resource.RLIMIT_RTPRIO)[0]
    if soft != resource.RLIM_INFINITY and soft < priority:
        raise ValueError(f'rt_priority {priority} needs an RLIMIT_RTPRIO of at least '
                         f'{priority} (ulimit -r is {soft}): see docs/hardware.md, real time')


class ProcessGroup:
    """A set of node processes started together and stopped together, never orphaned.

    ``rt_priority`` > 0: every process's node thread runs under SCHED_FIFO at that priority,
    ahead of every normal process of the machine (:func:`check_rt_priority`), from the moment
    its nodes are made (:data:`RT_PRIORITY_ENV`, cr_common.node.real_time).
    """

    def __init__(self, log_dir: str | os.PathLike, env: Mapping[str, str] | None = None,
                 rt_priority: int = 0):
        check_rt_priority(rt_priority)
        self.rt_priority = rt_priority
        self.log_dir = Path(log_dir)
        self.log_dir.mkdir(parents=True, exist_ok=True)
        self.env = dict(os.environ if env is None else env)
        if rt_priority:             # cr_common.node.real_time, once the nodes are made
            self.env[RT_PRIORITY_ENV] = str(rt_priority)
        self.processes: dict[str, subprocess.Popen] = {}
        self._logs: dict[str, IO] = {}
        self.commands: dict[str, list[str]] = {}
        self.restarts: dict[str, int] = {}
        self._log_start: dict[str, int] = {}

    def start(self, name: str, package: str, executable: str,
              args: Sequence[str] = ()) -> subprocess.Popen:
        """Start ``package``'s ``executable`` with ``args``; its output goes to ``<name>.log``."""
        if name in self.processes:
            raise ValueError(f'a process named {name!r} is already in the group')
        return self._spawn(name, [str(find_executable(package, executable)), *args])

    def _spawn(self, name: str, command: list[str]) -> subprocess.Popen:
        log = open(self.log_path(name), 'ab')
        self._logs[name] = log
        self._log_start[name] = log.tell()
        self.commands[name] = list(command)
        self.processes[name] = subprocess.Popen(
            command, stdout=log, stderr=subprocess.STDOUT, stdin=subprocess.DEVNULL,
            env=self.env, start_new_session=True,
            preexec_fn=_die_with_parent)
        return self.processes[name]

    def restart(self, name: str, args: Sequence[str] | None = None) -> subprocess.Popen:
        """Start the ended process ``name`` again (its command, or its executable with ``args``);
        its output goes on in the same log. Counted in :attr:`restarts`.
        """
        proc = self.processes[name]
        if proc.poll() is None:
            raise ValueError(f'{name} is still running')
        command = self.commands[name] if args is None else [self.commands[name][0], *args]
        self._logs.pop(name).close()
        self.restarts[name] = self.restarts.get(name, 0) + 1
        return self._spawn(name, command)

    def log_path(self, name: str) -> Path:
        return self.log_dir / f'{name.replace("/", "_")}.log'

    def log_text(self, name: str) -> str:
        """Everything the process wrote so far (also after :meth:`stop`)."""
        log = self._logs.get(name)
        if log is not None and not log.closed:
            log.flush()
        return self.log_path(name).read_text(errors='replace')

    def last_run_log(self, name: str) -> str:
        """What the process wrote since it was last (re)started."""
        self.log_text(name)    # flushed
        with open(self.log_path(name), 'rb') as f:
            f.seek(self._log_start.get(name, 0))
            return f.read().decode(errors='replace')

    def exited(self) -> dict[str, int]:
        """Exit codes of the processes that have ended, by name."""
        return {n: p.returncode for n, p in self.processes.items() if p.poll() is not None}

    def wait(self, name: str, timeout: float) -> int:
        return self.processes[name].wait(timeout)

    def kill(self, name: str, sig: int = signal.SIGKILL) -> None:
        """Send ``sig`` to one process (for tests of crash recovery) and reap it."""
        proc = self.processes[name]
        if proc.poll() is None:
            proc.send_signal(sig)
            proc.wait(10.0)

    def forget(self, name: str) -> None:
        """Drop an ended process from the group, so its name can be started again."""
        self.processes.pop(name)
        self.commands.pop(name, None)
        self._logs.pop(name).close()

    def stop(self, timeout: float = 10.0) -> dict[str, int]:
        """SIGINT every live process; SIGTERM, then SIGKILL, whatever is left after ``timeout``."""
        for sig, grace in ((signal.SIGINT, timeout), (signal.SIGTERM, 3.0), (signal.SIGKILL, 3.0)):
            live = [p for p in self.processes.values() if p.poll() is None]
            if not live:
                break
            for proc in live:
                try:
                    os.killpg(proc.pid, sig)
                except ProcessLookupError:
                    pass
            deadline = time.monotonic() + grace
            while time.monotonic() < deadline and any(p.poll() is None for p in live):
                time.sleep(0.02)
        codes = {n: p.wait() for n, p in self.processes.items()}
        for log in self._logs.values():
            log.close()
        return codes

    def __enter__(self) -> 'ProcessGroup':
        return self

    def __exit__(self, *exc) -> None:
        self.stop()


#: What a log line that says why a process failed holds, most telling first.
_CAUSE_PATTERNS = (re.compile(r'No space left on device'), re.compile(r'\[FATAL\]'),
                   re.compile(r'^[A-Za-z_.]*(Error|Exception)\b.*:'), re.compile(r'error:'),
                   re.compile(r'\[ERROR\]'))


def exit_cause(name: str, code: int, log: str = '') -> str:
    """One line on why process ``name`` ended with ``code`` (negative: killed by a signal),
    with the most telling line of its ``log``: ``simulator exited with code -9 (SIGKILL)``,
    ``recorder exited with code 1: ... No space left on device``.
    """
    text = f'{name} exited with code {code}'
    if code < 0:
        try:
            text += f' ({signal.Signals(-code).name})'
        except ValueError:
            pass
    lines = [ln.strip() for ln in log.splitlines() if ln.strip()]
    for pattern in _CAUSE_PATTERNS:
        hits = [ln for ln in lines if pattern.search(ln)]
        if hits:
            return f'{text}: {hits[-1][:300]}'
    return text


def main(argv: Sequence[str] | None = None) -> int:
    """``python -m cr_common.processes PACKAGE EXECUTABLE [ARGS...]``: what ``ros2 run`` does."""
    argv = list(sys.argv[1:] if argv is None else argv)
    if len(argv) < 2 or argv[0] in ('-h', '--help'):
        print('usage: ros2run PACKAGE EXECUTABLE [ARGS ...] [--ros-args ...]', file=sys.stderr)
        return 2
    try:
        path = find_executable(argv[0], argv[1])
    except ExecutableNotFound as err:
        print(f'ros2run: {err}', file=sys.stderr)
        return 1
    os.execv(str(path), [str(path), *argv[2:]])
    return 0  # not reached


if __name__ == '__main__':
    sys.exit(main())
