"""replay.html in a real browser: headless Chromium (Debian's ``chromium``) over the DevTools protocol.

The page written by ``simulate --meshcat`` is opened from disk with no server
running (it must open offline); the test waits for the scene, checks that the
scene tree holds the walls, bands and arm, that the page threw no script error,
that the values overlay prints numbers, and that the screenshot is not blank.
Without chromium the tests are skipped with the command that installs it.
"""

from __future__ import annotations

import io
from pathlib import Path

import numpy as np
import pytest

from chromium import INSTALL_HINT, Page, chromium_path

pytestmark = pytest.mark.skipif(chromium_path() is None, reason=INSTALL_HINT)

ROOT = Path(__file__).resolve().parents[1]
SCENARIO1 = ROOT / "diagrams" / "scenario1_multi_wall.yaml"

#: JavaScript: the scene node at a Meshcat path ("walls/C1") once its object has arrived, without creating nodes.
NODE = """(function(path) {{
  if (typeof viewer === "undefined") return false;
  var node = viewer.scene_tree.children["drake"];
  for (var name of path.split("/")) {{ if (!node || !node.children[name]) return false; node = node.children[name]; }}
  return Object.keys(node.children).length > 0;
}})("{path}")"""


@pytest.fixture(scope="module")
def replay(tmp_path_factory) -> Path:
    from drake_energy_ctrl.cli import main

    out = tmp_path_factory.mktemp("replay")
    assert main(["simulate", str(SCENARIO1), "--out", str(out), "--duration", "1.0", "--meshcat", "--no-plots",
                 "--quiet"]) == 0
    return out / "replay.html"


def pixels(png: bytes) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(io.BytesIO(png)).convert("RGB"), dtype=float)


def test_replay_opens_offline_with_the_walls_and_no_script_error(replay, tmp_path):
    with Page(replay.as_uri()) as page:
        page.wait_loaded()
        for path in ("walls/C1", "walls/C2", "bands/C1", "bands/C2", "robot/iiwa/iiwa_link_7", "points/iiwa_link_7",
                     "values/lambda"):
            assert page.wait_for(NODE.format(path=path), timeout=60), path
        assert not page.evaluate(NODE.format(path="walls/C3"))
        assert page.wait_for("viewer.animator.duration > 0.9")  # the recorded second is there
        page.evaluate("viewer.animator.pause(); viewer.animator.seek(0.8)")
        # The overlay follows the replay's time.
        overlay = page.wait_for('(function() { var t = document.getElementById("drake-energy-ctrl-values")'
                                '.textContent; return t.includes("t = 0.80 s") ? t : false; })()')
        page.pump(2.0)  # let it render
        png = page.screenshot(tmp_path / "replay.png")
        errors = list(page.errors)
    assert errors == []
    assert "lambda" in overlay and "E_total" in overlay and "n/a" not in overlay.split("closest wall")[0]
    image = pixels(png)
    assert image.shape == (800, 1280, 3)
    assert image.std() > 10.0  # not a blank page
    # The arm is drawn: the iiwa's orange covers a good patch of the picture (WebGL rendered).
    orange = (image[..., 0] > 180) & (image[..., 1] < 110) & (image[..., 2] < 90)
    assert orange.sum() > 2000


def test_a_page_with_a_script_error_is_caught(tmp_path):
    bad = tmp_path / "bad.html"
    bad.write_text('<html><body><script>console.error("broken"); undefined_function();</script></body></html>')
    with Page(bad.as_uri()) as page:
        page.wait_loaded()
        page.pump(0.5)
        png = page.screenshot(tmp_path / "bad.png")
        errors = list(page.errors)
    assert any("undefined_function" in e for e in errors)
    assert any("broken" in e for e in errors)
    assert pixels(png).std() < 1.0  # a blank page is recognised as blank
