#!/usr/bin/env python3
"""How long ``load_log`` takes on a 20 s log, against reading the same ``log.npz`` with numpy alone.

One run of this script makes (or takes, ``--log``) the log of scenario 1 over
its whole 20 s, then times, each in a fresh Python process so that nothing is
warm but the files in the page cache:

- ``numpy``: ``np.load`` of every array of the ``.npz`` -- the baseline, what
  reading the data costs at all;
- ``load_log``: the first ``wiring.logs.load_log`` in the process (the arrays
  and the ``RunModel`` rebuilt from the log's ``scenario_yaml``);
- ``load_log again``: a second ``load_log`` of the same log in that process (the
  model of a scenario text read before is not rebuilt).

Each is the median of ``--repeat`` fresh processes; the import of the package
is timed apart (it is paid once per process, whatever is loaded).  Prints
seconds and the ratio of each to the baseline.

    python scripts/bench_load_log.py [--log DIR] [--repeat 5]
"""

from __future__ import annotations

import argparse
import json
import statistics
import subprocess
import sys
import tempfile
from pathlib import Path

ROOT = Path(__file__).resolve().parents[1]

PROBE = r"""
import json, sys, time
import numpy as np
path = sys.argv[1]
t0 = time.perf_counter()
with np.load(path + "/log.npz", allow_pickle=False) as data:
    arrays = {k: data[k] for k in data.files}
t1 = time.perf_counter()
from drake_energy_ctrl.wiring.logs import load_log
t2 = time.perf_counter()
log = load_log(path)
t3 = time.perf_counter()
log = load_log(path)
t4 = time.perf_counter()
print(json.dumps({"numpy": t1 - t0, "import": t2 - t1, "load_log": t3 - t2, "load_log again": t4 - t3,
                  "samples": len(log["time"])}))
"""


def make_log(out: Path) -> Path:
    from drake_energy_ctrl.config import load_scenario
    from drake_energy_ctrl.studies.run import run_scenario

    run_scenario(load_scenario(ROOT / "diagrams" / "scenario1_multi_wall.yaml"), out, progress=False, plots=False)
    return out


def main(argv=None) -> int:
    p = argparse.ArgumentParser(description=__doc__.splitlines()[0])
    p.add_argument("--log", type=Path, default=None, help="a run's folder with log.npz (default: run scenario 1)")
    p.add_argument("--repeat", type=int, default=5, help="fresh processes per figure (default 5)")
    args = p.parse_args(argv)
    with tempfile.TemporaryDirectory() as tmp:
        folder = args.log or make_log(Path(tmp) / "scenario1")
        runs = [json.loads(subprocess.run([sys.executable, "-c", PROBE, str(folder)], check=True,
                                          capture_output=True, text=True).stdout)
                for _ in range(args.repeat)]
    median = {k: statistics.median(r[k] for r in runs) for k in ("numpy", "import", "load_log", "load_log again")}
    print(f"log: {runs[0]['samples']} samples ({folder}); median of {args.repeat} fresh processes")
    base = median["numpy"]
    for key in ("numpy", "load_log", "load_log again"):
        print(f"  {key:15s} {median[key]:7.3f} s  {median[key] / base:5.2f} x numpy")
    print(f"  {'import':15s} {median['import']:7.3f} s  (the package, once per process)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
