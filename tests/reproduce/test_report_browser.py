"""report.html as a person sees it: rendered in headless Chromium at 1,280 px, every image loads, no table is wider
than the page, every figure has a caption, Table I's rows carry the paper's names. A screenshot is kept (printed;
copied into ``$ESM_LIT_ARTIFACTS`` when set). Skipped when no Chromium binary is on PATH."""
from __future__ import annotations

import html
import json
import os
import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest

from esm_lit.artifacts.files import new_figure, save_figure
from esm_lit.cli import main
from esm_lit.reproduce.config import get_preset
from esm_lit.reproduce.context import Context
from esm_lit.reproduce.report import write_report

BROWSERS = ("chromium-headless-shell", "chromium", "chromium-browser")
WIDTH = 1280
#: appended to the test's copy of report.html: writes what the page looks like into a <pre id="check">
CHECK = """<script>
window.addEventListener('load', () => {
  const w = document.documentElement.clientWidth;
  const imgs = [...document.images].map(i => ({src: i.getAttribute('src'), w: i.naturalWidth, done: i.complete}));
  const tables = [...document.querySelectorAll('table')].map(t => ({w: t.scrollWidth,
                                                                    right: t.getBoundingClientRect().right}));
  const pre = document.createElement('pre'); pre.id = 'check';
  pre.textContent = 'CHECK' + JSON.stringify({page: w, imgs, tables}) + 'END';
  document.body.appendChild(pre);
});
</script>"""


def _browser() -> str:
    for name in BROWSERS:
        if shutil.which(name):
            return shutil.which(name)
    pytest.skip(f"no Chromium binary on PATH (looked for {', '.join(BROWSERS)}; on Debian: "
                "apt-get install chromium-headless-shell)")


def _run(browser: str, *args: str) -> str:
    cmd = [browser, "--headless", "--no-sandbox", "--disable-gpu", "--hide-scrollbars",
           f"--window-size={WIDTH},2000", "--virtual-time-budget=5000", *args]
    res = subprocess.run(cmd, capture_output=True, text=True, timeout=120)
    assert res.returncode == 0, (cmd, res.stderr[-2000:])
    return res.stdout


def check_in_browser(report_html: Path, shot_dir: Path) -> dict:
    """Screenshot of the report at 1,280 px and the page's own measurements (images, tables)."""
    browser = _browser()
    probe = report_html.with_name("report_check.html")  # beside the report: same relative image paths
    probe.write_text(report_html.read_text().replace("</body>", CHECK + "</body>"))
    dom = _run(browser, "--dump-dom", probe.as_uri())
    m = re.search(r'<pre id="check">CHECK(.*?)END</pre>', dom, re.S)
    assert m, dom[-2000:]
    page = json.loads(html.unescape(m.group(1)))
    shot = shot_dir / "report_1280.png"
    _run(browser, f"--screenshot={shot}", report_html.as_uri())
    assert shot.is_file() and shot.stat().st_size > 0
    if os.environ.get("ESM_LIT_ARTIFACTS"):
        dest = Path(os.environ["ESM_LIT_ARTIFACTS"])
        dest.mkdir(parents=True, exist_ok=True)
        shot = Path(shutil.copy(shot, dest / f"{report_html.parent.name}_report_1280.png"))
    print(f"report screenshot: {shot}")
    page["screenshot"] = shot
    return page


def _assert_as_seen(page: dict, n_images: int) -> None:
    assert len(page["imgs"]) == n_images, page["imgs"]
    broken = [i["src"] for i in page["imgs"] if not i["w"]]
    assert not broken, f"images that did not load: {broken}"
    wide = [t for t in page["tables"] if t["w"] > page["page"] or t["right"] > page["page"]]
    assert not wide, f"tables wider than the {page['page']} px page: {wide}"


def _png(path: Path, title: str) -> None:
    fig = new_figure(3, 2)
    ax = fig.add_subplot(1, 1, 1)
    ax.imshow(np.random.default_rng(0).random((8, 8))), ax.set_title(title)
    save_figure(fig, path.parent, path.stem)


def _synthetic_run(out: Path) -> Context:
    """A reproduce folder with fake stage results: every evaluation's figures, Table I rows with long names and a
    very long stage command (the cell that used to push a table past the page)."""
    names = {"fig4": ["fig4"], "fig5_mazes": ["fig5_mazes", "fig5_mazes_same_step", "fig5_mazes_extra"],
             "fig6": ["fig6c_pr", "fig6a_examples"], "table1": ["fig6b_global_maps"]}
    long_arg = "root=" + "/very/long/path/of/a/checkpoint" * 12
    results: dict = {"_meta": {"preset": "smoke", "commit": "abc1234", "seed": 0, "python": "3.11"}}
    for name, pngs in names.items():
        run_dir = out / "eval" / name
        for p in pngs:
            _png(run_dir / f"{p}.png", p)
        results[f"eval_{name}"] = {"status": "ok", "seconds": 1.0, "result": {"title": name, "run_dir": str(run_dir)},
                                   "argv": ["esm-lit", "evaluate", name.split("_")[0], long_arg]}
    cols = ["t", "model", "n_episodes", "mse", "cor", "mi", "loop_closures", "note"]
    results["eval_table1"]["result"].update(columns=cols, table=[
        [448, "HDU+BVU", 2, 0.014, 0.74, 0.24, 0, ""], [448, "ESMN", 2, 0.014, 0.74, 0.24, 1, ""],
        [448, "ESMN + pose graph (ours)", 2, 0.014, 0.90, 0.40, 1, ""],
        [448, "HDU+BVU, true egomotion (ours)", 2, 0.01, 0.85, 0.27, 0, ""]])
    (out / "stages.json").write_text(json.dumps(results))
    return Context(get_preset("smoke"), out, "csv", 1, 0)


def test_synthetic_report_renders_in_chromium(tmp_path):
    out = tmp_path / "synthetic"
    out.mkdir()
    ctx = _synthetic_run(out)
    md = write_report(ctx).read_text()
    # every figure has a caption under it naming its stage; Figure 5's same-step figure has its own
    figures = re.findall(r"^!\[[^\]]*\]\(([^)]+)\)\n(.*)$", md, re.M)
    assert len(figures) == 7 and all(c.startswith("*") and "Source: stage " in c for _, c in figures), figures
    captions = dict(figures)
    same, main_ = captions["eval/fig5_mazes/fig5_mazes_same_step.png"], captions["eval/fig5_mazes/fig5_mazes.png"]
    assert "same-step" in same and "same-step" not in main_ and "esm-lit evaluate fig5" in main_
    assert "camera" in captions["eval/fig4/fig4.png"]
    # Table I under the paper's names, ours marked, a short result says so beside the paper's number
    assert "| Table I, t = 448 | ESMN | 0.014 / 0.740 / 0.240 | 0.040 / 0.810 / 0.360 (ESMN) | " \
           "**falls short**: Cor, MI |" in md
    assert "| ESMN + pose graph (ours) | 0.014 / 0.900 / 0.400 | 0.040 / 0.810 / 0.360 (ESMN) | meets or beats" in md
    assert "| HDU+BVU, true egomotion (ours) | 0.010 / 0.850 / 0.270 | — | no paper number |" in md
    page_html = (out / "report.html").read_text()
    assert "<td><b>falls short</b>: Cor, MI</td>" in page_html and page_html.count("class='caption'") == 7
    page = check_in_browser(out / "report.html", tmp_path)
    _assert_as_seen(page, 7)


@pytest.mark.slow
def test_smoke_report_renders_in_chromium(tmp_path):
    """The real report of ``esm-lit reproduce preset=smoke``."""
    _browser()  # skip before the long run when there is no browser
    out = tmp_path / "smoke"
    assert main(["reproduce", "preset=smoke", f"out_dir={out}", "logger=csv", "workers=1"]) == 0
    md = (out / "report.md").read_text()
    n = len(re.findall(r"^!\[", md, re.M))
    assert n and n == len(re.findall(r"^!\[[^\]]*\]\([^)]+\)\n\*.*Source: stage ", md, re.M))  # all captioned
    assert "| ESMN |" in md and "HDU+BVU+PU+GU" not in md
    page = check_in_browser(out / "report.html", tmp_path)
    _assert_as_seen(page, n)
