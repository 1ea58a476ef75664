"""Layer 6: jobs made of runs.

- ``run``: one scenario simulated and written out (log, metrics, plots, replay);
- ``runner``: many runs on Dask; ``sweep``, ``sweep_task``, ``tune``: parameter studies;
- ``reproduce``: the paper's experiments side by side (``reproduce_report``: its ``report.md``);
- ``trials``: randomized trials (``trials_draw``: drawing one, ``trials_judge``: judging its log);
- ``edge``: edge cases; ``controller_periods``: the claims at slower controller periods.
"""
