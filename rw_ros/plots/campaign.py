"""The figure of a fault campaign: speed, current, bus voltage, with each active fault shaded.

    python -m rw_ros.plots.campaign PARAMS SCENARIO DURATION_S OUT.png

runs ``rw-ros simulate --scenario`` on the wheel of PARAMS (node /wheel_node) at 10 Hz rows and
draws it (the README's campaign figure, test/data/fault_campaign.png). Uses matplotlib's object
API with the Agg canvas, as `rw_ros.plots.plot` does.
"""

from __future__ import annotations

import sys
from collections.abc import Sequence
from pathlib import Path

import numpy as np
from matplotlib.backends.backend_agg import FigureCanvasAgg
from matplotlib.figure import Figure

from rw_ros.interface.names import DEFAULT_WHEEL_FQN
from rw_ros.offline.simulate import Row

_COLOURS = ('tab:red', 'tab:orange', 'tab:purple', 'tab:brown', 'tab:pink', 'tab:olive',
            'tab:cyan', 'tab:gray', 'tab:green')


def fault_spans(times_s: Sequence[float], faults: Sequence[str]) -> dict[str, list[tuple]]:
    """Per fault name, the (start s, end s) spans of the rows where it is listed."""
    spans: dict[str, list[tuple]] = {}
    open_at: dict[str, float] = {}
    for t, listed in zip(times_s, faults, strict=True):
        now = set(filter(None, listed.split(';')))
        for name in now - set(open_at):
            open_at[name] = t
        for name in set(open_at) - now:
            spans.setdefault(name, []).append((open_at.pop(name), t))
    for name, start in open_at.items():
        spans.setdefault(name, []).append((start, times_s[-1]))
    return spans


def campaign_figure(rows: Sequence[Row], title: str = '') -> Figure:
    """Three panels against time (true and measured speed, current, bus voltage), faults shaded."""
    t = np.array([r['time'] for r in rows])
    fig = Figure(figsize=(10.0, 7.5), layout='constrained')
    FigureCanvasAgg(fig)
    axes = fig.subplots(3, 1, sharex=True)
    axes[0].plot(t, [r['true_speed'] for r in rows], color='k', lw=1.2, label='true speed')
    axes[0].plot(t, [r['speed'] for r in rows], color='tab:blue', lw=0.8, ls='--',
                 label='measured (joint_states)')
    axes[0].set_ylabel('wheel speed [rad/s]')
    axes[1].plot(t, [r['current'] for r in rows], color='tab:green', lw=1.0)
    axes[1].set_ylabel('motor current [A]')
    axes[2].plot(t, [r['bus_voltage'] for r in rows], color='tab:red', lw=1.0)
    axes[2].set_ylabel('bus voltage [V]')
    axes[2].set_xlabel('time [s]')
    spans = fault_spans(list(t), [r['faults'] for r in rows])
    for colour, (name, intervals) in zip(_COLOURS, sorted(spans.items()), strict=False):
        for i, (a, b) in enumerate(intervals):
            for ax in axes:
                ax.axvspan(a, b, color=colour, alpha=0.15, lw=0,
                           label=name if ax is axes[0] and i == 0 else None)
    for ax in axes:
        ax.grid(True, alpha=0.4)
    axes[0].legend(loc='lower right', fontsize=8)
    if title:
        fig.suptitle(title)
    return fig


def main(argv: Sequence[str] | None = None) -> int:
    """Simulate PARAMS under SCENARIO for DURATION_S and write the campaign figure."""
    from rw_ros.model.tables import load_config
    from rw_ros.model.wheel.inputs import load_scenario
    from rw_ros.offline.simulate import simulate

    params, scenario, duration, out = argv if argv is not None else sys.argv[1:]
    config = load_config(params, DEFAULT_WHEEL_FQN)
    rows = list(simulate(config, None, float(duration), rate_hz=10.0,
                         scenario=load_scenario(scenario, config)))
    fig = campaign_figure(rows, f'{Path(scenario).name} on {Path(params).name}')
    Path(out).parent.mkdir(parents=True, exist_ok=True)
    fig.savefig(out, format='png', dpi=80)
    print(f'wrote {out}')
    return 0


if __name__ == '__main__':
    sys.exit(main())
