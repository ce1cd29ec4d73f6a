"""Regenerate ``filter_panel.png``, the figure of the live filter panel in the filter-design chapter.

The panel (:func:`imuvib.tuning.build_panel`) is built in its default state on the bundled ``bellanca_varying``
log, its controls are rendered by the ipywidgets HTML manager vendored by ``make assets`` and its plot by the
same callback the live panel runs; headless Chromium takes the screenshot::

    make assets && python book/images/filter_panel.py
"""

import json
import subprocess
import sys
import tempfile
from pathlib import Path

import matplotlib

matplotlib.use("Agg")

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT))

import imuvib.data as data  # noqa: E402
from imuvib import spectra, tuning  # noqa: E402
from imuvib.io import ACC, GYRO  # noqa: E402
from imuvib.plots import DEG  # noqa: E402


def main() -> None:
    from ipywidgets.embed import embed_data

    log = data.load("bellanca_varying")
    fs = log.attrs["fs"]
    lines = spectra.engine_lines(log[GYRO + ACC].to_numpy(), fs, rpm=log["rpm"].to_numpy())
    t = log.index.to_numpy() - log.index[0]
    panel = tuning.build_panel(log["gyro_y"].to_numpy(), fs, f0=lines.harmonics, t=t, scale=DEG, unit="°/s",
                               draw=False)
    vendor = ROOT / "_assets" / "vendor"
    with tempfile.TemporaryDirectory() as tmp:
        tmp = Path(tmp)
        tuning.plot_tune(panel.result, scale=DEG, unit="°/s").savefig(tmp / "plot.png", dpi=90, bbox_inches="tight")
        d = embed_data(views=[panel])
        (tmp / "panel.html").write_text(f"""<html><head><meta charset="utf-8">
<script src="{(vendor / 'require.js').as_uri()}"></script>
<script src="{(vendor / 'embed-amd.js').as_uri()}" data-jupyter-widgets-cdn-only="true"></script>
<style>body{{font-family:sans-serif;margin:8px;width:728px}}</style></head><body>
<script type="application/vnd.jupyter.widget-state+json">{json.dumps(d["manager_state"])}</script>
<script type="application/vnd.jupyter.widget-view+json">{json.dumps(d["view_specs"][0])}</script>
<img src="plot.png" style="width:728px"></body></html>""")
        subprocess.run(["chromium", "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
                        "--allow-file-access-from-files", "--virtual-time-budget=10000", "--window-size=748,1010",
                        f"--user-data-dir={tmp / 'profile'}",
                        f"--screenshot={Path(__file__).with_name('filter_panel.png')}", (tmp / "panel.html").as_uri()],
                       check=True, capture_output=True)


if __name__ == "__main__":
    main()
