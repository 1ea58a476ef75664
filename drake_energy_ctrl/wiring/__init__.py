"""Layer 4: one run as a Drake diagram.

- ``run_model``: the typed model of a run (``RunModel``) built from a scenario and the controller plant;
- ``builder``: the station, the controller, the desired pose, people and loggers wired into one diagram;
- ``logs``: the run's loggers, the streamed log and ``load_log``;
- ``view``: an interactive Meshcat view of a scenario.
"""
