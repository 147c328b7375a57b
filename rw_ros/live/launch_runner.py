"""`rw-ros launch`: the closed loop's nodes as separate processes, as the launch file starts them.

One params file describes the whole spacecraft (doc/interface.md). The plan is
read from it: one `wheel_node` per namespace of the spacecraft section's `wheels` list, then
`spacecraft_node` and `attitude_controller_node` in the root namespace, each started as
`<executable> --ros-args -r __ns:=NS --params-file FILE` (plus `-p use_sim_time:=true` when the
spacecraft publishes `/clock`). `launch/closed_loop.launch.py` builds its `Node` actions from the
same plan, so both start the same executables, namespaces and params file.

The children run in their own sessions, so a Ctrl-C at a terminal reaches this process only, and
it passes the signal on once: SIGINT or SIGTERM stops every node, as does the end of `--duration`.
"""

from __future__ import annotations

import signal
import subprocess
import sys
import threading
import time
from collections.abc import Callable, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import IO, Any, Protocol

from rw_ros.interface.names import (
    CONTROLLER_NODE,
    NODE_MODULES,
    SPACECRAFT_NODE,
    WHEEL_NODE,
    fqn,
)
from rw_ros.model.spacecraft import MAX_WHEELS
from rw_ros.nodes import stopping
from rw_ros.params.errors import ParamsFileError
from rw_ros.params.loader import read_params_file

EXECUTABLES = NODE_MODULES
"""Console-script name (as `ros2 run rw_ros NAME`) -> the module whose `main` it runs."""

SPACECRAFT_FQN = fqn('/', SPACECRAFT_NODE)
STOP_GRACE_S = 15.0
"""How long a node may take to end after the stop signal before it is killed (and failed)."""



def _prepare_child() -> None:
    """In the child, before exec: the stop signals held until the program's handlers are in
    place (`stopping.hold_in_child`: one sent while it starts is not lost), and SIGTERM when
    the launcher dies."""
    stopping.hold_in_child()
    _die_with_parent()


def _die_with_parent() -> None:
    """In the child, before exec: SIGTERM when the launcher dies (Linux prctl PR_SET_PDEATHSIG).

    The standard library has no call for it; ctypes reaches libc's prctl. Elsewhere: nothing.
    The signal follows the thread that started the child: start nodes from a thread that lives
    as long as they should (the launcher's main thread does).
    """
    import ctypes
    import ctypes.util

    try:
        libc = ctypes.CDLL(ctypes.util.find_library('c') or 'libc.so.6', use_errno=True)
        libc.prctl(1, signal.SIGTERM)  # 1 = PR_SET_PDEATHSIG
    except (OSError, AttributeError):
        pass

class LaunchError(Exception):
    """The params file cannot be launched; the message says which value and why."""


@dataclass(frozen=True)
class NodeLaunch:
    """One node of the plan: which executable, in which namespace, from which params file."""

    executable: str
    namespace: str
    params_file: str
    use_sim_time: bool
    overrides: tuple[tuple[str, str], ...] = ()
    """`-p NAME:=VALUE` after the params file (the staged start's held clock)."""

    @property
    def fqn(self) -> str:
        """The node's fully qualified name with its default node name."""
        return fqn(self.namespace, self.executable)

    def ros_args(self) -> list[str]:
        """The `--ros-args` part of the command line."""
        args = ['--ros-args', '-r', f'__ns:={self.namespace}', '--params-file', self.params_file]
        if self.use_sim_time:
            args += ['-p', 'use_sim_time:=true']
        for name, value in self.overrides:
            args += ['-p', f'{name}:={value}']
        return args

    def command(self) -> list[str]:
        """The command line of this node's process, from this Python environment."""
        return [sys.executable, '-m', EXECUTABLES[self.executable], *self.ros_args()]


def _namespace(value: Any, source: str) -> str:
    if not isinstance(value, str) or not value.strip('/') or value != '/' + value.strip('/'):
        raise LaunchError(f"{source}: parameter 'wheels' of {SPACECRAFT_FQN}: {value!r} is not "
                          "a wheel namespace (allowed: a name like '/rw1')")
    return value


def plan(params_file: str | Path, controller: bool = True) -> list[NodeLaunch]:
    """The nodes the loop of `params_file` needs: its wheels, the spacecraft, the controller.

    Raises LaunchError when the spacecraft section or its `wheels` list is missing or malformed;
    every other value is checked by the node it belongs to (which refuses to start on it).
    """
    source = str(params_file)
    try:
        spacecraft = read_params_file(params_file, SPACECRAFT_FQN)
    except ParamsFileError as err:
        raise LaunchError(str(err)) from None
    wheels = spacecraft.get('wheels')
    if not isinstance(wheels, list) or not wheels:
        raise LaunchError(f"{source}: parameter 'wheels' of {SPACECRAFT_FQN}: {wheels!r} "
                          "(required: a list of wheel namespaces, e.g. ['/rw1', '/rw2', '/rw3'])")
    if len(wheels) > MAX_WHEELS:  # one process each: refused before any starts
        raise LaunchError(f"{source}: parameter 'wheels' of {SPACECRAFT_FQN}: a list of "
                          f'{len(wheels)} wheels (allowed: at most {MAX_WHEELS})')
    namespaces = [_namespace(w, source) for w in wheels]
    if len(set(namespaces)) != len(namespaces):
        raise LaunchError(f"{source}: parameter 'wheels' of {SPACECRAFT_FQN}: {wheels!r} names "
                          'a wheel twice (allowed: distinct namespaces)')
    sim_time = spacecraft.get('clock.publish') is True
    nodes = [NodeLaunch(WHEEL_NODE, ns, source, sim_time) for ns in namespaces]
    nodes.append(NodeLaunch(SPACECRAFT_NODE, '/', source, sim_time))
    if controller:
        nodes.append(NodeLaunch(CONTROLLER_NODE, '/', source, sim_time))
    return nodes


class NodeProcess:
    """A running node (or the recorder) of a launch."""

    def __init__(self, label: str, command: Sequence[str], out: IO[bytes] | None) -> None:
        self.label = label
        # A session of its own: a terminal's Ctrl-C reaches the launcher only, which passes it on.
        # A launcher that dies without passing anything on (SIGKILL) takes its children along.
        self.proc = subprocess.Popen(list(command), stdout=out, stderr=subprocess.STDOUT
                                     if out is not None else None, start_new_session=True,
                                     preexec_fn=_prepare_child)
        self.killed = False

    @property
    def pid(self) -> int:
        """The process id."""
        return self.proc.pid

    def signal(self, sig: int) -> None:
        """Send `sig` if the process still runs."""
        if self.proc.poll() is None:
            try:
                self.proc.send_signal(sig)
            except ProcessLookupError:
                pass

    def finish(self, deadline: float) -> int:
        """Wait until `deadline` (monotonic s), then kill; return the exit status."""
        try:
            return self.proc.wait(max(0.0, deadline - time.monotonic()))
        except subprocess.TimeoutExpired:
            self.killed = True
            self.proc.kill()
            return self.proc.wait()


class Launch:
    """Start every process of a plan; stop them all together; report which failed."""

    def __init__(self, nodes: Sequence[NodeLaunch], extra: Sequence[tuple[str, list[str]]] = (),
                 log_dir: Path | None = None, echo: IO[str] | None = sys.stderr) -> None:
        self.nodes = list(nodes)
        self.extra = list(extra)
        self.log_dir = log_dir
        self.echo = echo
        self.processes: list[NodeProcess] = []
        self._logs: list[IO[bytes]] = []

    def say(self, text: str) -> None:
        """One line on the launch's terminal, ``rw-ros launch: TEXT``."""
        if self.echo is not None:
            print(f'rw-ros launch: {text}', file=self.echo, flush=True)

    def start(self, stop: Callable[[], bool] = lambda: False) -> str | None:
        """Start every process (each node's output to a file in log_dir, or to this terminal);
        None: nothing stands in the way (`stop` is for a staged start, which can be waiting)."""
        jobs = [(n.fqn, n.command()) for n in self.nodes] + self.extra
        for label, command in jobs:
            out = None
            if self.log_dir is not None:
                self.log_dir.mkdir(parents=True, exist_ok=True)
                out = open(self.log_dir / (label.strip('/').replace('/', '.') + '.log'), 'wb')
                self._logs.append(out)
            process = NodeProcess(label, command, out)
            self.processes.append(process)
            self.say(f'started {label} (pid {process.pid})')
        return None

    def ended(self) -> list[NodeProcess]:
        """The processes that have ended by themselves."""
        return [p for p in self.processes if p.proc.poll() is not None]

    def stop(self, sig: int = signal.SIGINT, grace_s: float = STOP_GRACE_S) -> dict[str, int]:
        """Signal every process at once, wait for all (kill after grace_s); label -> status."""
        for p in self.processes:
            p.signal(sig)
        deadline = time.monotonic() + grace_s
        statuses = {p.label: p.finish(deadline) for p in self.processes}
        for log in self._logs:
            log.close()
        return statuses

    def failures(self, statuses: dict[str, int]) -> list[str]:
        """What failed, one phrase each: a non-zero status, or a process that had to be killed."""
        out = []
        for p in self.processes:
            if p.killed:
                out.append(f'{p.label} did not stop within {STOP_GRACE_S:g} s and was killed')
            elif statuses[p.label] != 0:
                out.append(f'{p.label} exited with status {statuses[p.label]}')
        return out


def loop_settings(params_file: str | Path) -> tuple[float, str]:
    """(the spacecraft's clock.speed, the controller's command_mode) of a loop file; a value
    the file does not give validly is its table's default (its node refuses the file then)."""
    from rw_ros.model.attitude import CONTROLLER
    from rw_ros.model.spacecraft import SPACECRAFT
    from rw_ros.model.tables import read_node_params
    from rw_ros.params.errors import ParameterError

    out: list[Any] = []
    for table, node_fqn, name in ((SPACECRAFT, SPACECRAFT_FQN, 'clock.speed'),
                                  (CONTROLLER, fqn('/', CONTROLLER_NODE), 'command_mode')):
        try:
            values = read_node_params(params_file, node_fqn, table)
            out.append(table.to_flat(table.from_flat(values))[name])
        except (ParameterError, ParamsFileError):
            out.append(table.specs[name].default)
    return out[0], out[1]


class Starts(Protocol):
    """What `run` needs of a launch: `Launch`, or `rw_ros.live.staged_start.StagedStart`."""

    def say(self, text: str) -> None: ...
    def start(self, stop: Callable[[], bool] = ...) -> str | None: ...
    def ended(self) -> list[NodeProcess]: ...
    def stop(self, sig: int = ..., grace_s: float = ...) -> dict[str, int]: ...
    def failures(self, statuses: dict[str, int]) -> list[str]: ...


def run(launch: Starts, duration_s: float | None = None) -> int:
    """Run a launch in the foreground until SIGINT, SIGTERM, --duration or a node's end.

    A staged start (`rw_ros.live.staged_start`, for --record) holds the clock until the
    recorder has subscribed to every topic of the plan; a problem there is said, not fatal."""
    received: list[int] = []
    wake = threading.Event()

    def on_signal(sig: int, frame: object) -> None:
        received.append(sig)
        wake.set()

    previous = {s: signal.signal(s, on_signal) for s in (signal.SIGINT, signal.SIGTERM)}
    received.extend(stopping.received()[:1])  # one that came while `rw-ros launch` started
    early: list[NodeProcess] = []
    try:
        if not received:
            problem = launch.start(stop=lambda: bool(received))
            if problem:
                launch.say(f'{problem}; the recording may miss the start')
        end = None if duration_s is None else time.monotonic() + duration_s
        while not received and not early:
            if end is not None and time.monotonic() >= end:
                break
            wake.wait(0.1 if end is None else max(0.0, min(0.1, end - time.monotonic())))
            early = launch.ended()
        why = (signal.Signals(received[0]).name if received else
               f'{early[0].label} ended' if early else f'{duration_s:g} s passed')
        launch.say(f'{why}: stopping every node')
    finally:
        # The signal received is passed on; the end of --duration or of a node sends SIGINT.
        statuses = launch.stop(received[0] if received else signal.SIGINT)
        for s, handler in previous.items():
            signal.signal(s, handler)
    failed = launch.failures(statuses)
    failed += [f'{p.label} ended before the launch was stopped' for p in early
               if statuses[p.label] == 0]
    for line in failed:
        launch.say(line)
    if not failed:
        launch.say(f'all {len(statuses)} processes stopped cleanly')
    return 1 if failed else 0
