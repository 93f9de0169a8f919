"""Checks of generated HTML pages: links and images resolve, PNGs are not flat, and the
page as a real browser (headless Chromium) renders it."""

from __future__ import annotations

import re
import shutil
import subprocess
from pathlib import Path

import numpy as np
import pytest


def check_links(page: Path) -> int:
    """Every ``href``/``src`` of ``page`` (single-quoted, as the report writes them)
    resolves: the file exists, its ``#fragment`` is an ``id`` in it, a ``.png`` is a PNG.
    Returns the number of links checked."""
    urls = re.findall(r"(?:href|src)='([^']+)'", page.read_text())
    for url in urls:
        path, _, frag = url.partition("#")
        target = (page.parent / path) if path else page
        assert target.exists(), f"{page.name}: {url} -> missing {target}"
        if frag:
            assert f"id='{frag}'" in target.read_text(), f"{page.name}: {url}: no id {frag}"
        if target.suffix == ".png":
            assert target.read_bytes()[:4] == b"\x89PNG", url
    return len(urls)


def not_flat(png: Path) -> None:
    """A figure of a fair size with drawn content: many distinct colours, not one field."""
    import matplotlib.image as mpimg

    a = mpimg.imread(png)
    assert a.shape[0] > 200 and a.shape[1] > 400
    assert len(np.unique((a[..., :3] * 255).astype(int).reshape(-1, 3), axis=0)) > 50


def chromium():
    exe = shutil.which("chromium") or shutil.which("chromium-browser")
    if exe is None:
        pytest.skip("no chromium on PATH (apt-get install chromium) for the browser check")
    return exe


#: Appended to a copy of a page: after load, the body lists the images that did not
#: load (naturalWidth 0) and the number of images and heat-map links.
_PROBE = ("<script>window.addEventListener('load', function () {"
          "var bad = [], imgs = document.images;"
          "for (var i = 0; i < imgs.length; i++) {"
          "  if (!imgs[i].complete || imgs[i].naturalWidth === 0) bad.push(imgs[i].src); }"
          "document.body.setAttribute('data-images', String(imgs.length));"
          "document.body.setAttribute('data-broken', bad.join(' '));"
          "document.body.setAttribute('data-hm-links',"
          "  String(document.querySelectorAll('table.hm td a').length));"
          "document.body.setAttribute('data-verdict',"
          "  String(document.querySelectorAll('table.verdict tr').length));"
          "});</script>")


def browser_probe(page: Path, shot: Path | None = None) -> dict[str, str]:
    """Load ``page`` in headless Chromium: ``images`` (count), ``broken`` (the images
    that did not load), ``hm_links`` (heat-map cell links) and ``verdict`` (rows of the
    verdict table), from the rendered DOM; a screenshot to ``shot`` if given."""
    exe = chromium()
    probe = page.parent / f"_probe_{page.name}"
    probe.write_text(page.read_text().replace("</body>", _PROBE + "</body>"))
    try:
        dom = subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                              "--allow-file-access-from-files",
                              "--dump-dom",
                              probe.resolve().as_uri()], capture_output=True, text=True,
                             timeout=120, check=True).stdout
        if shot is not None:
            subprocess.run([exe, "--headless", "--no-sandbox", "--disable-gpu",
                            f"--screenshot={shot}", "--window-size=1300,2400",
                            page.resolve().as_uri()], capture_output=True, timeout=120,
                           check=True)
    finally:
        probe.unlink()
    body = re.search(r"<body([^>]*)>", dom).group(1)
    attrs = dict(re.findall(r'data-([a-z-]+)="([^"]*)"', body))
    return {"images": attrs.get("images"), "broken": attrs.get("broken"),
            "hm_links": attrs.get("hm-links"), "verdict": attrs.get("verdict")}


