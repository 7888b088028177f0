"""``report.html``: one page beside the files of a ``film`` run (videos, figures, metrics, config).

Everything is referenced relatively, so the folder can be moved or served as it is. A small
script on the page checks what a reader would: that the videos decode and that no figure is
blank, and writes the outcome into the page (``data-*`` attributes on ``<body>`` and a status
line), which is also what the test in ``tests/test_report.py`` reads back from headless Chromium.
"""

from __future__ import annotations

import html
import json
from pathlib import Path

from dronecine.files import atomic_output

FIGURES = (
    ("topview.png", "Top view: subject, camera path and headings, optimal viewpoints (paper Fig. 10a)"),
    ("quality_curves.png", "Viewpoint quality over the camera azimuth at one instant (paper Fig. 5)"),
    ("quality_map.png", "Active quality over time with the action regions and the waypoints (paper Fig. 7)"),
    ("error_distributions.png", "Distributions of the screen-space and viewpoint errors (paper Figs. 11-12)"),
    ("safety.png", "Safety by truth: clearance to the nearest joint, and where the drone believed the subject was"),
)

_CHECK = """
<script>
(function () {
  const status = document.getElementById("selfcheck");
  const body = document.body;
  const videos = Array.from(document.querySelectorAll("video"));
  const images = Array.from(document.querySelectorAll("img.figure"));
  let pending = videos.length + images.length;
  const done = () => { if (--pending <= 0) { body.dataset.checked = "1";
    status.textContent = "self-check: videos " + (body.dataset.videosOk || "none") + ", figures " +
      (body.dataset.figuresUnverifiable ? "not checked (a page opened from disk may not read its images;"
       + " serve the folder over http to check)" : (body.dataset.figuresOk || "none")); } };
  let videosOk = 0, figuresOk = 0;
  videos.forEach(v => {
    const ok = () => { videosOk++; body.dataset.videosOk = videosOk + "/" + videos.length; done(); };
    if (v.readyState >= 2) ok(); else {
      v.addEventListener("loadeddata", ok, {once: true});
      v.addEventListener("error", () => { body.dataset.videoError = "1"; done(); }, {once: true});
    }
    v.load();
  });
  images.forEach(img => {
    const measure = () => { try {
      const c = document.createElement("canvas");
      c.width = img.naturalWidth; c.height = img.naturalHeight;
      const g = c.getContext("2d"); g.drawImage(img, 0, 0);
      const d = g.getImageData(0, 0, c.width, c.height).data;
      let lo = 255, hi = 0;
      for (let i = 0; i < d.length; i += 16) { lo = Math.min(lo, d[i]); hi = Math.max(hi, d[i]); }
      if (c.width > 0 && hi - lo > 32) { figuresOk++; body.dataset.figuresOk = figuresOk + "/" + images.length; }
    } catch (e) { body.dataset.figuresUnverifiable = "1"; }  // file:// pages may not read their images back
      done();
    };
    if (img.complete) measure(); else { img.addEventListener("load", measure, {once: true});
                                        img.addEventListener("error", done, {once: true}); }
  });
  if (pending === 0) done();
})();
</script>
"""


def _cell(v) -> str:
    if v is None:
        return "—"
    return html.escape(f"{v:.4g}" if isinstance(v, float) else str(v))


def _table(summary: dict) -> str:
    rows = "".join(f"<tr><th>{html.escape(k)}</th><td>{_cell(v)}</td></tr>" for k, v in summary.items())
    return f"<table class='metrics'>{rows}</table>"


def _page(title: str, body: str) -> str:
    return f"""<!doctype html>
<html lang="en"><head><meta charset="utf-8"><title>{html.escape(title)}</title>
<style>
body {{ font-family: system-ui, sans-serif; margin: 2em auto; max-width: 1100px; color: #222; }}
figure {{ margin: 1.5em 0; }} img.figure, video {{ max-width: 100%; border: 1px solid #ddd; }}
table.metrics {{ border-collapse: collapse; }} table.metrics th, table.metrics td {{ padding: 2px 10px;
 border-bottom: 1px solid #eee; text-align: left; }} pre {{ background: #f6f6f6; padding: 1em; overflow: auto; }}
#selfcheck {{ color: #777; font-size: 0.9em; }}
</style></head>
<body>
<h1>{html.escape(title)}</h1>
<p id="selfcheck">self-check: running…</p>
{body}
{_CHECK}
</body></html>
"""


def _videos(items: tuple[tuple[str, str, int], ...]) -> str:
    return "".join(f"<figure><video controls muted preload='auto' width='{w}'><source src='{name}' type='video/mp4'>"
                   f"</video><figcaption>{html.escape(caption)}</figcaption></figure>" for name, caption, w in items)


def write_crew_report(out_dir: str | Path, summary: dict, config: dict, drones: int, videos: bool) -> Path:
    """The crew's page: the programme (the live cut), the edit, the multiview and each camera's
    footage, the top view with the shots, the crew's figures and every drone's own report."""
    out = Path(out_dir)
    films = _videos((("program.mp4", "The programme: the live cut", 640),
                     ("edit.mp4", "The offline edit", 640),
                     ("multiview.mp4", "Every camera, the live one framed in red (a vision mixer's multiview)",
                      960))
                    + tuple((f"drone_{k}/footage.mp4", f"Camera {k}", 480) for k in range(drones))) if videos else ""
    crew = {k: v for k, v in summary.items() if k != "per_drone"}
    links = " ".join(f"<a href='drone_{k}/report.html'>drone {k}</a>" for k in range(drones))
    title = f"dronecine — {summary.get('clip', '')}, a crew of {drones}, method {summary.get('method', '')}"
    body = f"""<h2>Footage</h2>{films or "<p>(videos skipped: --no-video)</p>"}
<h2>Figures</h2><figure><img class='figure' src='crew_topview.png' alt='top view'><figcaption>Every drone's path
(thick where it was live), and the cut and the edit as shots coloured by camera</figcaption></figure>
<h2>Metrics</h2>{_table(crew)}
<p>Each drone's own report: {links}. Per frame: <a href="cut.csv">cut.csv</a>, each drone's
trajectory.csv; everything as JSON: <a href="metrics.json">metrics.json</a>.</p>
<h2>Configuration</h2><pre>{html.escape(json.dumps(config, indent=2))}</pre>"""
    path = out / "report.html"
    with atomic_output(path) as fh:
        fh.write(_page(title, body))
    return path


def write_report(out_dir: str | Path, summary: dict, config: dict, videos: bool) -> Path:
    out = Path(out_dir)
    figures = "".join(
        f"<figure><img class='figure' src='{name}' alt='{html.escape(caption)}'><figcaption>{html.escape(caption)}"
        "</figcaption></figure>" for name, caption in FIGURES if (out / name).exists())
    films = _videos((("footage.mp4", "What the drone's camera sees", 640),
                     ("overview.mp4", "Top view beside the camera view (paper Fig. 10)", 1000))) if videos else ""
    title = f"dronecine — {summary.get('clip', '')}, method {summary.get('method', '')}"
    body = f"""<h2>Footage</h2>{films or "<p>(videos skipped: --no-video)</p>"}
<h2>Figures</h2>{figures}
<h2>Metrics</h2>{_table(summary)}
<p>Per-frame values: <a href="trajectory.csv">trajectory.csv</a>; everything as JSON:
<a href="metrics.json">metrics.json</a>.</p>
<h2>Configuration</h2><pre>{html.escape(json.dumps(config, indent=2))}</pre>"""
    page = _page(title, body)
    path = out / "report.html"
    with atomic_output(path) as fh:
        fh.write(page)
    return path
