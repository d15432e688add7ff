"""Process management for the training graph, without ROS: start each node as its own process, stop them cleanly.

Each node runs as ``sys.executable -P -m <module> --ros-args --params-file <config yaml> -p name:=value ...`` so it
works from a pip install and from the source tree alike, with stdout and stderr going to ``<log_dir>/<name>.log``.
``-P`` (Python 3.11+; on 3.10 a bootstrap that drops the entry) keeps the working directory off ``sys.path``: a file
there named like a module the node imports cannot run inside it. The environment is passed on as it is
(``PYTHONPATH`` of a sourced ROS install, ``PYTHONUNBUFFERED``).
The caller hands in the environment of a private domain
(``fuzzy_q_ros.orchestration.ros_domain.reserve_domain().env()``), so
the children discover only each other, on loopback.

A graph can place its children: pin them to CPUs (:func:`lockstep_placement`: the lockstep pair on one CPU, the rest
elsewhere) and run them under the ``SCHED_BATCH`` policy (no wake-up preemption, see :class:`Graph`).
Every child also gets the graph's Fast DDS profile (``config/fastdds_profile.xml``, :func:`middleware_env`) unless
the caller's environment names its own.

Children run in their own session: a Ctrl-C in the terminal reaches the launcher only, which then stops them in
order (:meth:`Graph.stop`: SIGINT, wait, then SIGTERM, then SIGKILL). :meth:`Graph.check` turns a child that
exited on its own into a :class:`NodeExitedError` error naming the node, its exit code and the tail of its log;
:meth:`Graph.exited` lists such children for a supervisor, which can :meth:`Graph.restart` one of them (its log goes
on in the same file) or :meth:`Graph.stop_node` one alone.
"""

from __future__ import annotations

import contextlib
import fcntl
import math
import os
import signal
import subprocess
import sys
import tempfile
import time
from collections.abc import Iterable, Mapping, Sequence, Set
from dataclasses import dataclass, field
from pathlib import Path
from typing import IO

import psutil
import yaml

from fuzzy_q_ros.errors import FuzzyQError

PACKAGE = "fuzzy_q_ros"
NODE_MODULES = {
    "sim_node": "sim_node.node",
    "learner_node": "fuzzy_q_ros.nodes.learner_node",
    "monitor_node": "fuzzy_q_ros.nodes.monitor_node",
}
"""Node name -> the module whose ``main()`` runs it (``python -m`` works for each)."""
LOG_TAIL_LINES = 20
FASTDDS_PROFILE = "fastdds_profile.xml"
FASTDDS_PROFILE_VARIABLES = ("FASTRTPS_DEFAULT_PROFILES_FILE", "FASTDDS_DEFAULT_PROFILES_FILE")
"""The variables Fast DDS reads its default XML profiles from (2.x, the Jazzy one, reads the first)."""
DISCOVERY_RANGE_VARIABLE = "ROS_AUTOMATIC_DISCOVERY_RANGE"
NODE_UMASK = 0o077
"""The node processes' umask: the shared-memory segments Fast DDS creates for them (``/dev/shm/fastrtps_*``), and
every file they write, are readable by their user only."""
LOCKSTEP_PAIR = ("sim_node", "learner_node")

ParameterValue = bool | int | float | str | list[int] | list[float]


class NodeExitedError(FuzzyQError):
    """A node process ended while the graph should have been running."""


def config_dir() -> Path:
    """The directory of the node config files: the source tree's ``config/`` when running from a checkout or an
    editable install, else the installed ``share/fuzzy_q_ros/config`` (ament index, then ``sys.prefix``)."""
    candidates = [Path(__file__).resolve().parents[2] / "config"]
    with contextlib.suppress(ImportError, LookupError, OSError):
        from ament_index_python.packages import get_package_share_directory

        candidates.append(Path(get_package_share_directory(PACKAGE)) / "config")
    candidates.append(Path(sys.prefix) / "share" / PACKAGE / "config")
    found = next((candidate for candidate in candidates if candidate.is_dir()), None)
    if found is not None:
        return found
    raise FuzzyQError(f"no config directory found; looked in {', '.join(str(c) for c in candidates)}")


def middleware_env(environ: Mapping[str, str] = os.environ) -> dict[str, str]:
    """The variables that put a process on the graph's Fast DDS profile: ``FASTRTPS_DEFAULT_PROFILES_FILE`` (the
    shipped ``config/fastdds_profile.xml``) and ``ROS_AUTOMATIC_DISCOVERY_RANGE=SYSTEM_DEFAULT``; or ``{}`` when
    ``environ`` already names another Fast DDS profile file (the user's choice wins; the private domain's
    ``LOCALHOST`` range then stays).

    The profile restricts Fast DDS to shared memory and UDP on 127.0.0.1 (every socket bound to loopback, discovery
    by unicast to loopback, no multicast) and turns off the heartbeat piggyback, which on the graph's RELIABLE
    KEEP_LAST topics costs an ACKNACK round per message (see the file). ``SYSTEM_DEFAULT`` keeps rmw_fastrtps from
    laying its own discovery settings over the profile: its ``LOCALHOST`` range adds a UDP transport whose sockets
    are bound to every interface.
    """
    ours = str(config_dir() / FASTDDS_PROFILE)
    if any(environ.get(name) not in (None, "", ours) for name in FASTDDS_PROFILE_VARIABLES):
        return {}
    return {FASTDDS_PROFILE_VARIABLES[0]: ours, DISCOVERY_RANGE_VARIABLE: "SYSTEM_DEFAULT"}


def lockstep_placement(names: Iterable[str], available: Set[int] | None = None,
                       pair_cpu: int | None = None) -> dict[str, frozenset[int]]:
    """CPU sets for the graph nodes ``names``: sim_node and learner_node share ``pair_cpu`` (default: the highest
    CPU of ``available``, itself by default the CPUs this process may run on), every other node gets the other CPUs;
    ``{}`` with one CPU.

    In lockstep the sim and the learner take turns (each waits for the other's message), so one CPU serves both,
    and the monitor's work and its middleware threads stay off it: a wake-up across CPUs costs more than the step's
    own work (docs/decisions/0003-cpu-placement.md). :func:`claim_pair_cpu` picks a ``pair_cpu`` that no other
    graph on this host uses.
    """
    cpus = sorted(os.sched_getaffinity(0) if available is None else available)
    if len(cpus) < 2:
        return {}
    chosen = cpus[-1] if pair_cpu is None else pair_cpu
    if chosen not in cpus:
        raise FuzzyQError(f"pair CPU {chosen} is not one of the CPUs {cpus}")
    pair, rest = frozenset((chosen,)), frozenset(cpus) - {chosen}
    return {name: pair if name in LOCKSTEP_PAIR else rest for name in names}


@dataclass
class PairCpu:
    """The CPU a graph's lockstep pair is pinned to, held by an exclusive ``flock`` on
    ``$TMPDIR/fuzzy_q_ros_cpu_<n>.lock`` while the graph runs, so that another graph on this host takes another CPU
    (``cpu`` None: one CPU, nothing to place). A context manager; leaving it releases the claim."""

    cpu: int | None
    held: bool = False
    _fd: int = -1

    def release(self) -> None:
        if self._fd >= 0:
            os.close(self._fd)
            self._fd, self.held = -1, False

    def __enter__(self) -> PairCpu:
        return self

    def __exit__(self, *_exc: object) -> None:
        self.release()


def claim_pair_cpu(available: Set[int] | None = None, load_interval: float = 0.2,
                   lock_dir: Path | None = None) -> PairCpu:
    """The CPU for a new graph's lockstep pair: the highest CPU of ``available`` (default: this process's) that no
    other graph on this host has claimed (the locks in ``lock_dir``, default the temporary directory), claimed for
    this one; when every CPU is claimed, the least loaded over ``load_interval`` seconds, unclaimed (two graphs then
    share it, as few as the machine allows)."""
    cpus = sorted(os.sched_getaffinity(0) if available is None else available)
    if len(cpus) < 2:
        return PairCpu(None)
    for cpu in reversed(cpus):
        fd = os.open((lock_dir or Path(tempfile.gettempdir())) / f"fuzzy_q_ros_cpu_{cpu}.lock",
                     os.O_CREAT | os.O_RDWR, 0o600)
        try:
            fcntl.flock(fd, fcntl.LOCK_EX | fcntl.LOCK_NB)
        except BlockingIOError:
            os.close(fd)
            continue
        return PairCpu(cpu, True, fd)
    load = psutil.cpu_percent(interval=load_interval, percpu=True)
    return PairCpu(min(cpus, key=lambda cpu: (load[cpu] if cpu < len(load) else 100.0, -cpu)))


def place(pid: int, name: str, cpus: Set[int]) -> None:
    """Pin process ``pid`` (node ``name``) to ``cpus`` and put it under ``SCHED_BATCH`` (:class:`Graph`); what the OS
    refuses is reported on stderr and left as it was."""
    try:
        os.sched_setaffinity(pid, cpus)
    except OSError as error:
        print(f"fuzzy_q: could not pin {name} to CPUs {sorted(cpus)} ({error}); it runs unpinned", file=sys.stderr)
    try:
        os.sched_setscheduler(pid, os.SCHED_BATCH, os.sched_param(0))
    except OSError as error:
        print(f"fuzzy_q: could not run {name} under SCHED_BATCH ({error}); it keeps its policy", file=sys.stderr)


def format_parameter(value: ParameterValue) -> str:
    """A value as the YAML text of a ``-p name:=value`` override that rcl parses back to the same type (a list or
    tuple of one scalar type as a YAML flow sequence: an array parameter)."""
    if isinstance(value, list | tuple):
        if not value or len({type(item) for item in value}) != 1 or isinstance(value[0], list | tuple):
            raise FuzzyQError(f"an array parameter override must be a non-empty list of one scalar type, got {value!r}")
        return "[" + ", ".join(format_parameter(item) for item in value) + "]"
    if isinstance(value, bool):
        return "true" if value else "false"
    if isinstance(value, int):
        return str(value)
    if isinstance(value, float):
        if not math.isfinite(value):
            raise FuzzyQError(f"a parameter override must be finite, got {value}")
        text = repr(value)
        mantissa, e, exponent = text.partition("e")
        return f"{mantissa}.0{e}{exponent}" if e and "." not in mantissa else text
    if isinstance(value, str):
        try:
            plain = bool(value) and isinstance(yaml.safe_load(value), str)
        except yaml.YAMLError:
            plain = False
        return value if plain else "'" + value.replace("'", "''") + "'"
    raise FuzzyQError(f"a parameter override must be a bool, int, float or str, got {type(value).__name__}")


@dataclass(frozen=True)
class NodeSpec:
    """One node process: its name (a key of :data:`NODE_MODULES` or any module), its config file and overrides, and
    the module's own ``arguments`` (before the ROS arguments)."""

    name: str
    module: str
    params_file: Path | None = None
    overrides: Mapping[str, ParameterValue] = field(default_factory=dict)
    arguments: tuple[str, ...] = ()

    @classmethod
    def of(cls, name: str, **overrides: ParameterValue) -> NodeSpec:
        """The spec of a graph node with its installed or source ``config/<name>.yaml`` and ``overrides``."""
        if name not in NODE_MODULES:
            raise FuzzyQError(f"unknown node {name!r}; known: {', '.join(NODE_MODULES)}")
        params = config_dir() / f"{name}.yaml"
        if not params.is_file():
            raise FuzzyQError(f"the config file of {name} is missing: {params}")
        return cls(name, NODE_MODULES[name], params, dict(overrides))

    def command(self) -> list[str]:
        """The child's argv: ``python -P -m module [arguments] --ros-args [--params-file F] [-p name:=value ...]``."""
        argv = [*interpreter_prefix(self.module), *self.arguments, "--ros-args"]
        if self.params_file is not None:
            argv += ["--params-file", str(self.params_file)]
        for name, value in self.overrides.items():
            argv += ["-p", f"{name}:={format_parameter(value)}"]
        return argv


def interpreter_prefix(module: str) -> list[str]:
    """``python -P -m module``: run ``module`` as ``__main__`` with no working-directory entry on ``sys.path``
    (on Python 3.10, which lacks ``-P``, a ``-c`` bootstrap removes the entry before running the module)."""
    if sys.version_info >= (3, 11):  # noqa: UP036 (setup.py still installs on 3.10)
        return [sys.executable, "-P", "-m", module]
    bootstrap = f"import runpy, sys; del sys.path[0]; sys.argv[0] = {module!r}; runpy.run_module({module!r}, " \
                "run_name='__main__', alter_sys=True)"
    return [sys.executable, "-c", bootstrap]


def log_tail(path: Path, lines: int = LOG_TAIL_LINES) -> str:
    """The last ``lines`` lines of a log file ('' if it does not exist)."""
    try:
        text = path.read_text(errors="replace")
    except FileNotFoundError:
        return ""
    return "\n".join(text.rstrip().splitlines()[-lines:])


def describe_exit(code: int) -> str:
    """``exit code 2`` or ``killed by SIGKILL`` for a Popen return code."""
    if code < 0:
        with contextlib.suppress(ValueError):
            return f"killed by {signal.Signals(-code).name}"
        return f"killed by signal {-code}"
    return f"exit code {code}"


@dataclass
class Child:
    """A started node process and its log."""

    spec: NodeSpec
    process: subprocess.Popen
    log_path: Path
    log: IO[bytes]


def end_group(child: Child) -> None:
    """SIGTERM to whatever an ended child left running in its process group (e.g. the web viewer a killed monitor
    started); the child is the leader of its own session, so the group holds only what it started."""
    if child.process.poll() is not None:
        with contextlib.suppress(ProcessLookupError, PermissionError):
            os.killpg(child.process.pid, signal.SIGTERM)


class Graph:
    """Node processes started together on one environment and stopped together; a context manager.

    ``env`` (e.g. the private domain's variables) is laid over ``os.environ`` for every child, and
    :func:`middleware_env` over both. Children run under the umask :data:`NODE_UMASK`. ``cpus`` maps node names to
    the CPUs they may run on (e.g. :func:`lockstep_placement`).
    A placed node also runs under the ``SCHED_BATCH`` policy, which any user may choose: a thread it wakes does
    not preempt it. In lockstep a node wakes its peer on the same CPU with every message it publishes; under the
    default policy the peer (and its middleware threads) preempted the publisher after its first message of a step,
    so the step's three messages cost three wake-ups of the learner. Under ``SCHED_BATCH`` the publisher finishes
    its step and the peer takes all of it at once (docs/decisions/0003-cpu-placement.md). Both are set on the
    child's main thread as soon as it is started, before the interpreter has started any other thread, so every
    thread the node makes inherits them. A placement the OS refuses is reported on stderr and the node runs where
    and how the OS places it.
    """

    def __init__(self, specs: Sequence[NodeSpec], log_dir: Path, env: Mapping[str, str],
                 cpus: Mapping[str, Set[int]] | None = None) -> None:
        names = [spec.name for spec in specs]
        if len(set(names)) != len(names):
            raise FuzzyQError(f"node names must be unique, got {names}")
        self.specs = list(specs)
        self.log_dir = Path(log_dir)
        merged = {**os.environ, **env}
        self.env = {**merged, **middleware_env(merged)}
        self.cpus = dict(cpus or {})
        self.children: list[Child] = []

    def start(self, names: Sequence[str] | None = None, *, append: bool = False) -> None:
        """Start the nodes named (default: every node) that are not running yet; their output goes to
        ``<log_dir>/<name>.log`` (overwritten, or continued when ``append``)."""
        self.log_dir.mkdir(parents=True, exist_ok=True)
        started = {child.spec.name for child in self.children}
        unknown = set(names or ()) - {spec.name for spec in self.specs}
        if unknown:
            raise FuzzyQError(f"no node named {', '.join(sorted(unknown))} in this graph")
        for spec in self.specs:
            if spec.name in started or (names is not None and spec.name not in names):
                continue
            log_path = self.log_dir / f"{spec.name}.log"
            log = log_path.open("ab" if append else "wb")
            process = subprocess.Popen(
                spec.command(),
                stdin=subprocess.DEVNULL,
                stdout=log,
                stderr=subprocess.STDOUT,
                env=self.env,
                start_new_session=True,
                umask=NODE_UMASK,
            )
            self.children.append(Child(spec, process, log_path, log))
            if spec.name in self.cpus:
                place(process.pid, spec.name, self.cpus[spec.name])

    def __enter__(self) -> Graph:
        self.start()
        return self

    def __exit__(self, *exc_info: object) -> None:
        self.stop()

    def pids(self) -> dict[str, int]:
        """Node name -> process id."""
        return {child.spec.name: child.process.pid for child in self.children}

    def cpu_seconds(self) -> dict[str, float]:
        """Node name -> user + system CPU seconds so far of each running process (Linux ``/proc/<pid>/stat``)."""
        tick = os.sysconf("SC_CLK_TCK")
        seconds = {}
        for child in self.children:
            with contextlib.suppress(FileNotFoundError, ProcessLookupError):
                fields = Path(f"/proc/{child.process.pid}/stat").read_text().rsplit(")", 1)[1].split()
                seconds[child.spec.name] = (int(fields[11]) + int(fields[12])) / tick
        return seconds

    def exited(self) -> list[tuple[Child, int]]:
        """The children that have ended, with their return codes (still listed until restarted or stopped)."""
        return [(child, code) for child in self.children if (code := child.process.poll()) is not None]

    def restart(self, name: str, **overrides: ParameterValue) -> None:
        """Start node ``name`` again (it must have ended or been stopped) with its overrides updated by
        ``overrides``; its log goes on in the same file after a line saying so."""
        child = self._child(name)
        if child.process.poll() is None:
            raise FuzzyQError(f"{name} is still running; stop it before restarting it")
        end_group(child)
        child.log.close()
        self.children.remove(child)
        spec = child.spec
        spec = NodeSpec(spec.name, spec.module, spec.params_file, {**spec.overrides, **overrides}, spec.arguments)
        self.specs = [spec if s.name == name else s for s in self.specs]
        with child.log_path.open("ab") as log:
            log.write(f"\n--- restarted after {describe_exit(child.process.returncode)} ---\n".encode())
        self.start([name], append=True)

    def stop_node(self, name: str, timeout: float = 15.0, kill_timeout: float = 5.0) -> int:
        """Stop node ``name`` alone (SIGINT, then SIGTERM, then SIGKILL, as :meth:`stop`); its return code."""
        process = self._child(name).process
        for signum, wait in ((signal.SIGINT, timeout), (signal.SIGTERM, kill_timeout), (signal.SIGKILL, kill_timeout)):
            if process.poll() is not None:
                break
            with contextlib.suppress(ProcessLookupError):
                process.send_signal(signum)
            with contextlib.suppress(subprocess.TimeoutExpired):
                process.wait(timeout=wait)
        return process.returncode

    def _child(self, name: str) -> Child:
        for child in self.children:
            if child.spec.name == name:
                return child
        raise FuzzyQError(f"no started node named {name} in this graph")

    def check(self) -> None:
        """Raise :class:`NodeExitedError` (after stopping the others) if any node process has ended."""
        for child in self.children:
            code = child.process.poll()
            if code is not None:
                self.stop()
                raise NodeExitedError(self.exit_report(child, code, "ended while the graph was running"))

    def exit_report(self, child: Child, code: int, what: str) -> str:
        """A message naming the node, how it ended and the tail of its log."""
        tail = log_tail(child.log_path)
        body = f"\n{tail}" if tail else " (its log is empty)"
        return f"{child.spec.name} {what} ({describe_exit(code)}); last lines of {child.log_path}:{body}"

    def stop(self, timeout: float = 15.0, kill_timeout: float = 5.0) -> dict[str, int]:
        """Stop every node still running: SIGINT, wait up to ``timeout`` s, then SIGTERM, wait ``kill_timeout`` s,
        then SIGKILL. Returns node name -> return code (negative: the signal that ended it). Idempotent."""
        self._signal_all(signal.SIGINT)
        if self._wait_all(timeout):
            self._signal_all(signal.SIGTERM)
            if self._wait_all(kill_timeout):
                self._signal_all(signal.SIGKILL)
                self._wait_all(kill_timeout)
        for child in self.children:
            end_group(child)
            child.log.close()
        return {child.spec.name: child.process.returncode for child in self.children}

    def stop_checked(self, timeout: float = 15.0) -> dict[str, int]:
        """:meth:`stop`, then raise :class:`NodeExitedError` for the first node that did not exit with code 0."""
        codes = self.stop(timeout)
        for child in self.children:
            if codes[child.spec.name] != 0:
                raise NodeExitedError(self.exit_report(child, codes[child.spec.name], "did not stop cleanly"))
        return codes

    def _signal_all(self, signum: int) -> None:
        for child in self.children:
            if child.process.poll() is None:
                with contextlib.suppress(ProcessLookupError):
                    child.process.send_signal(signum)

    def _wait_all(self, timeout: float) -> bool:
        """Wait until every child has exited or ``timeout`` s passed; True if some are still running."""
        deadline = time.monotonic() + timeout
        for child in self.children:
            with contextlib.suppress(subprocess.TimeoutExpired):
                child.process.wait(timeout=max(0.0, deadline - time.monotonic()))
        return any(child.process.poll() is None for child in self.children)
