"""The report as a person reads it, in headless Chromium (pipeline/report/browser.py).

Needs Debian's ``chromium`` (``.ci/run`` installs it where missing); skipped elsewhere, except under CI.
"""

from __future__ import annotations

import base64
import os

import pytest

from pipeline.report.browser import check_in_browser, find_chromium
from test_report import project, render  # noqa: F401  (the synthetic project fixture of the report tests)

pytestmark = pytest.mark.skipif(find_chromium() is None and not os.environ.get("CI"),
                                reason="no Chromium (apt-get install chromium)")


def _png() -> str:
    import io

    import matplotlib

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt

    fig, ax = plt.subplots(figsize=(2, 1), dpi=50)
    ax.plot([0, 1], [0, 1])
    buffer = io.BytesIO()
    fig.savefig(buffer, format="png")
    plt.close(fig)
    return base64.b64encode(buffer.getvalue()).decode()


def _page(body: str) -> str:
    return f"<!doctype html><html><head><meta charset='utf-8'><title>t</title></head><body>{body}</body></html>"


HEADLINE = "<h2 id='headline'>Headline</h2><p>text</p><table><tr><th>a</th></tr><tr><td>1</td></tr></table>"


def test_a_good_page_passes_and_leaves_a_screenshot(tmp_path):
    page = tmp_path / "good.html"
    page.write_text(_page(HEADLINE + f"<img alt='fig' src='data:image/png;base64,{_png()}'>"))
    result = check_in_browser(page, tmp_path / "shot.png")
    assert result.problems() == []
    assert result.images == 1 and result.headline["rows"] == 2
    assert (tmp_path / "shot.png").read_bytes().startswith(b"\x89PNG")


def test_broken_images_console_errors_and_a_hidden_headline_are_found(tmp_path):
    page = tmp_path / "bad.html"
    page.write_text(_page("<div style='height:3000px'></div>" + HEADLINE
                          + "<img alt='broken' src='data:image/png;base64,iVBORw0KGgoAAAA='>"
                          + "<script>console.error('boom')</script>"))
    problems = check_in_browser(page).problems()
    assert "image does not decode: broken" in problems
    assert any(p.startswith("console: boom") for p in problems)
    assert any(p.startswith("headline table not visible on the first screen") for p in problems)


def test_the_pipeline_report_passes(project, tmp_path):
    """The report built from the synthetic project of test_report.py."""
    root, _ = project
    cfg, _, _ = render(root)
    result = check_in_browser(root / cfg.report.output, tmp_path / "report.png")
    assert result.problems() == [], result.problems()
    assert result.images >= 7
