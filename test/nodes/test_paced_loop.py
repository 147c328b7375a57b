"""The paced clock is honest when slow (issue 18, points 2 and 5).

A wheel alive but slow is waited for: the pace drops, the spacecraft WARNs with the pace achieved
and who held it back, its status says what it waits for once nothing moved for a few seconds,
and the wheel is not flagged timed out. A node on use_sim_time without /clock says it waits.

The slow wheel is a wheel process stopped with SIGSTOP: alive (in the graph) and answering
nothing until SIGCONT, for as long as the test needs, whatever the machine's load.
"""

from __future__ import annotations

import signal

from diagnostic_msgs.msg import DiagnosticArray, DiagnosticStatus
from loop_helpers import RUN_WAIT_S, SPACECRAFT_STATUS, Loop, loop_yaml
from node_helpers import WheelProcess, wait_for, write_params

from rw_ros.nodes.pace import BY_DESIGN, STALL_S, PaceWatch


def test_the_pace_report_names_who_held_the_clock_back() -> None:
    watch = PaceWatch(now_s=0.0, clock_ns=0)
    watch.note(('/rw2',), 0.0)
    watch.note(('/rw2', 'controller'), 1.5)
    watch.stepped(500_000_000, 1.8)  # 0.5 model s in 2 wall s
    watch.note((), 1.8)
    line = watch.report(speed=1.0, now_s=2.0)
    assert line is not None
    assert 'at 0.25 model s per wall s' in line and 'clock.speed 1' in line
    assert line.index('/rw2 (90%') < line.index('controller (15%')
    # keeping the pace asked for is no limit; at speed 0.0 no pace is asked for
    watch.note((BY_DESIGN,), 2.0)
    watch.stepped(2_600_000_000, 4.0)
    assert watch.report(speed=1.0, now_s=4.0) is None
    assert watch.report(speed=0.0, now_s=6.0) is None


def test_a_loop_standing_still_says_what_it_waits_for() -> None:
    watch = PaceWatch(now_s=10.0)
    watch.note(('publishers of the wheel topics',), 10.0)
    assert watch.stall(10.0 + STALL_S / 2) is None
    words = watch.stall(10.0 + STALL_S + 1.0)
    assert words is not None and 'waiting for publishers of the wheel topics' in words
    watch.stepped(1_000_000_000, 20.0)
    assert watch.stall(20.5) is None


def test_a_wheel_alive_but_slow_is_waited_for_and_named(tmp_path) -> None:  # noqa: ANN001
    loop = Loop(tmp_path, loop_yaml(timeout_s=600.0))
    diagnostics = loop.probe.collect('/diagnostics', DiagnosticArray, depth=10000)

    def spacecraft_diagnostics() -> list[DiagnosticStatus]:
        return [s for m in diagnostics.snapshot() for s in m.status
                if s.name == SPACECRAFT_STATUS[0]]
    try:
        loop.start_all()
        (result,) = loop.probe.set_parameters('/spacecraft_node', {'clock.speed': 1.0})
        assert result.successful, result.reason
        loop.run_until(1.0)
        wheel = loop.procs['/rw2'].proc
        wheel.send_signal(signal.SIGSTOP)
        try:
            def waiting() -> DiagnosticStatus | None:
                return next((s for s in spacecraft_diagnostics()
                             if 'waiting for /rw2' in s.message), None)
            said = wait_for(waiting, RUN_WAIT_S)
            assert said, [s.message for s in spacecraft_diagnostics()][-5:]
            # waited for, not flagged: WARN, the wheel not timed out (a process stopped for
            # longer than DDS's lease leaves the graph and is then flagged: not tested here)
            assert waiting().level == DiagnosticStatus.WARN, waiting().message
            values = {kv.key: kv.value for kv in waiting().values}
            assert values['wheels_timed_out'] == '' and values['waiting_for'] == '/rw2', values
            warned = wait_for(lambda: any('paced clock at' in line and '/rw2' in line
                                          for line in loop.procs['spacecraft'].output()
                                          .splitlines()), RUN_WAIT_S)
            assert warned, loop.logs()
            held_at = loop.model_time()
        finally:
            wheel.send_signal(signal.SIGCONT)
        loop.run_until(held_at + 1.0)  # it goes on once the wheel answers again
        assert wait_for(lambda: any(s['wheels_timed_out'] == '' and float(s['t']) > held_at
                                    for s in loop.spacecraft_status()), RUN_WAIT_S)
    finally:
        codes = loop.close()
    assert codes == dict.fromkeys(codes, 0)


def test_a_node_on_sim_time_without_a_clock_says_it_waits(tmp_path) -> None:  # noqa: ANN001
    params = write_params(tmp_path, 'p.yaml', {'model': 'ideal', 'publish_rate': 10.0})
    proc = WheelProcess(['--params-file', str(params), '-r', '__ns:=/t_no_clock',
                         '-p', 'use_sim_time:=true'], tmp_path / 'node.log')
    try:
        # every few seconds, not once: two such lines
        assert wait_for(lambda: proc.output().count('waiting for /clock') >= 2, RUN_WAIT_S), \
            proc.output()
    finally:
        code = proc.stop()
    assert code == 0, proc.output()


def test_rw_ros_launch_records_from_the_first_period(tmp_path) -> None:  # noqa: ANN001
    """`rw-ros launch FILE --record DIR` starts as the demo does: every fixed-rate topic of the
    bag, read back, starts at model time 0 and holds every period from there on, or the
    recorder named what it lacks: at clock.speed 0 a recorder the machine starves for longer
    than the publishers' history (TELEMETRY_QOS) loses samples, and DDS tells it so."""
    import sys

    from rw_ros.files.bags import open_bag
    from rw_ros.interface.telemetry import OPTIONAL_TELEMETRY, WHEEL_TELEMETRY, stamp_ns
    from rw_ros.nodes.spacecraft_node import CLOCK_START_NS

    params = tmp_path / 'loop.yaml'
    params.write_text(loop_yaml().replace('speed: 1.0e-9', 'speed: 0.0'), encoding='utf-8')
    bag = tmp_path / 'bag'
    launch = WheelProcess([], tmp_path / 'launch.log', ros=False, command=[
        sys.executable, '-m', 'rw_ros.cli', 'launch', str(params), '--record', str(bag),
        '--duration', '5'])  # wall s from the clock's release: the start is what counts
    try:
        assert launch.wait(RUN_WAIT_S + 60.0) == 0, launch.output()
    finally:
        launch.stop()
    out = launch.output()
    assert 'clock released (clock.speed 0)' in out, out
    recorded = open_bag(bag)
    period_ns = round(1e9 / 20.0)  # the test loop's publish_rate
    fixed_rate = [t for t in WHEEL_TELEMETRY if t not in OPTIONAL_TELEMETRY]
    topics = ['/imu', '/angular_momentum', '/accel', '/pose'] + [
        f'{ns}/{t}' for ns in ('/rw1', '/rw2', '/rw3') for t in fixed_rate]
    for topic in topics:
        stamps = sorted({stamp_ns(m) for _, m in recorded.messages[topic]})
        assert len(stamps) > 5, topic
        assert stamps[0] == CLOCK_START_NS, f'{topic}: {stamps[:5]}'  # model time 0
        assert all((s - CLOCK_START_NS) % period_ns == 0 for s in stamps), topic
        missing = (stamps[-1] - stamps[0]) // period_ns + 1 - len(stamps)
        if missing:  # said at the end, from the stamps and from DDS
            assert f'{missing} stamps missing' in _report_line(out, topic), out
            assert f'  {topic}: DDS reported ' in out, out


def _report_line(output: str, topic: str) -> str:
    """The line of `topic` in the report `rw-ros record` prints at the end."""
    return next((line for line in output.splitlines() if line.startswith(f'  {topic} [')), '')
