"""``replay.html``: Meshcat's recording of a run as one self-contained page, with the values as numbers.

``write_replay(meshcat, path, log)`` saves ``Meshcat.StaticHtml()`` (the scene
tree with the walls, bands, arm, points and gauges, and the recorded
animation: it opens offline, with no server) and adds a small overlay in the
top-left corner that prints lambda, beta, E_total, the closest wall distance
and the fault flag at the animation's current time, read from the run log
(sampled at ``OVERLAY_RATE``) embedded in the page.

``scene_paths(html)`` lists the Meshcat paths a saved page sets, decoded from
its embedded commands; the tests use it to check that a page holds
``walls/C1`` without a browser.
"""

from __future__ import annotations

import base64
import json
import re
from pathlib import Path

import numpy as np

from drake_energy_ctrl.viz.values import closest_distance

OVERLAY_RATE = 25.0  # samples per second of the embedded values
OVERLAY_ID = "drake-energy-ctrl-values"

_OVERLAY = """
<div id="{id}" style="position:fixed;left:8px;top:8px;z-index:10;background:rgba(255,255,255,0.85);
  font:13px monospace;padding:6px 9px;border-radius:4px;white-space:pre;pointer-events:none"></div>
<script id="{id}-data" type="application/json">{data}</script>
<script>
(function() {{
  var data = JSON.parse(document.getElementById("{id}-data").textContent);
  var box = document.getElementById("{id}");
  function fmt(x, d) {{ return (x === null || !isFinite(x)) ? "  n/a" : x.toFixed(d); }}
  function show() {{
    // The animation's own time (also after a seek while paused, which the animator's display time misses).
    var anim = (typeof viewer !== "undefined") ? viewer.animator : null;
    var action = anim ? anim.actions.find(function(a) {{ return a._clip.duration > 0; }}) : null;
    var t = action ? action.time : (anim ? anim.time : 0);
    var i = Math.max(0, Math.min(data.time.length - 1, Math.round(t * data.rate)));
    box.textContent = data.name + "   t = " + fmt(data.time[i], 2) + " s\\n" +
      "lambda   " + fmt(data.lambda[i], 3) + "\\n" +
      "beta     " + fmt(data.beta[i], 3) + "\\n" +
      "E_total  " + fmt(data.E_total[i], 3) + " J  (E_max " + data.E_max + " J)\\n" +
      "closest wall " + fmt(data.closest_wall_mm[i], 1) + " mm\\n" +
      "fault    " + (data.fault[i] > 0.5 ? "YES" : "no");
  }}
  show();
  setInterval(show, 100);
}})();
</script>
"""


def overlay_data(log) -> dict:
    """The values the overlay prints, resampled to ``OVERLAY_RATE`` (JSON-ready lists; NaN as null)."""
    t = np.asarray(log["time"], dtype=float)
    model = log.model
    if len(t) == 0:
        grid, idx = np.zeros(0), np.zeros(0, dtype=int)
    else:
        grid = np.arange(0.0, t[-1] + 0.5 / OVERLAY_RATE, 1.0 / OVERLAY_RATE)
        idx = np.clip(np.searchsorted(t, grid), 0, len(t) - 1)
    acts_on = np.asarray(model.acts_on, dtype=bool)
    d = np.asarray(log["wall_distance"])[idx] if len(idx) else np.zeros((0,) + acts_on.shape)
    closest = [1000.0 * closest_distance(di, acts_on) for di in d]

    def clean(x):
        return [None if not np.isfinite(v) else round(float(v), 6) for v in x]

    return {
        "name": model.name,
        "rate": OVERLAY_RATE,
        "E_max": model.E_max,
        "time": clean(t[idx]),
        "lambda": clean(np.asarray(log["lambda"])[idx]),
        "beta": clean(np.asarray(log["beta"])[idx]),
        "E_total": clean(np.asarray(log["E_total"])[idx]),
        "closest_wall_mm": clean(closest),
        "fault": clean(np.asarray(log["fault"])[idx]),
    }


def replay_html(meshcat, log=None) -> str:
    """The page: Meshcat's static HTML, plus the values overlay when ``log`` is given."""
    html = meshcat.StaticHtml()
    if log is None:
        return html
    data = json.dumps(overlay_data(log)).replace("</", "<\\/")
    overlay = _OVERLAY.format(id=OVERLAY_ID, data=data)
    head, sep, tail = html.rpartition("</body>")
    return head + overlay + sep + tail if sep else html + overlay


def write_replay(meshcat, path, log=None) -> Path:
    """Write ``replay_html`` to ``path``; returns it."""
    path = Path(path)
    path.write_text(replay_html(meshcat, log))
    return path


_COMMAND = re.compile(r'fetch\("data:application/octet-binary;base64,([A-Za-z0-9+/=]+)"\)')
_PATH = re.compile(rb"/drake/[A-Za-z0-9_./<>-]+")


def scene_paths(html: str) -> set[str]:
    """Meshcat paths (under ``/drake/``, without it) that a static page's embedded commands address."""
    paths = set()
    for blob in _COMMAND.findall(html):
        for p in _PATH.findall(base64.b64decode(blob)):
            paths.add(p.decode()[len("/drake/") :])
    return paths
