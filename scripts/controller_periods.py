"""Slower robots: scenarios 1-4 with the controller as a zero-order hold of 1, 2, 5 and 10 ms.

Runs the shipped scenario files (``diagrams/``, published joint friction) with
``robot.controller_period`` at each period (the plant at 1 ms) through the
project's runner, then prints the claim table (``drake_energy_ctrl/studies/controller_periods.py``)
and writes it, with the rows, into ``--out``::

    .venv/bin/python scripts/controller_periods.py --out out/controller_periods            # serial
    .venv/bin/python scripts/controller_periods.py --out out/controller_periods --workers 2
    .venv/bin/python scripts/controller_periods.py --out /tmp/cp --scenarios 1 --periods 0.001,0.01 --duration 2
    .venv/bin/python scripts/controller_periods.py --out out/cp_printed --damping-injection printed   # eq. 15 as printed

Exit status 2 with one line for a bad option.
"""

from __future__ import annotations

import argparse
import sys


def _periods(text: str) -> tuple[float, ...]:
    try:
        return tuple(float(p) for p in text.split(",") if p.strip())
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be seconds separated by commas, e.g. 0.001,0.005, got {text!r}") from None


def main(argv=None) -> int:
    from drake_energy_ctrl.studies.controller_periods import PERIODS, run_study
    from drake_energy_ctrl.common.validation import ConfigError

    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--out", default="out/controller_periods", help="output folder (rows, report.md, report.json)")
    p.add_argument("--periods", type=_periods, default=PERIODS, help="controller periods, s (default 0.001,0.002,0.005,0.01)")
    p.add_argument("--scenarios", default=None, help="comma-separated keys of the paper's scenarios (default 1,2,3,4)")
    p.add_argument("--duration", type=float, default=None, help="cut every run at this many seconds (a quick look)")
    p.add_argument("--workers", type=int, default=0, help="0: serial in this process (default); N: a local Dask cluster")
    p.add_argument("--damping-injection", choices=("bounded", "printed"), default=None,
                   help="eq. 15 as printed or bounded in every run (default: as the files say, bounded)")
    p.add_argument("--keep-signals", action="store_true", help="keep each run's main log signals in OUT/signals/")
    p.add_argument("--quiet", action="store_true", help="no progress bar")
    args = p.parse_args(argv)
    keys = None if args.scenarios is None else {k.strip() for k in args.scenarios.split(",") if k.strip()}
    if keys is not None and not keys <= {"1", "2", "3", "4"}:
        print(f"error: --scenarios: the paper's scenarios are 1, 2, 3, 4, got {sorted(keys)}", file=sys.stderr)
        return 2
    from drake_energy_ctrl.config.robot import hold_steps

    for period in args.periods:  # the shipped scenarios step their plants at 1 ms
        try:
            hold_steps(period, 0.001)
        except ConfigError as e:
            print(f"error: --periods{str(e).removeprefix('controller_period')}", file=sys.stderr)
            return 2
    try:
        data = run_study(args.out, periods=args.periods, scenarios=keys, duration=args.duration, workers=args.workers,
                         progress=not args.quiet, keep_signals=args.keep_signals,
                         damping_injection=args.damping_injection)
    except ConfigError as e:
        print(f"error: {e}", file=sys.stderr)
        return 2
    from drake_energy_ctrl.studies.controller_periods import claim_table

    print("\n".join(claim_table(data)))
    print(f"\nwrote {args.out}/report.md, report.json ({data['wall_time_s']:.0f} s)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
