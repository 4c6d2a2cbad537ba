"""The built documentation, read in headless Chromium as a reader without a network reads it.

Every page of the session's one docs build (the fixture ``docs_build`` of ``conftest.py``) is
served from 127.0.0.1 and opened once; no other host name resolves, so a page that needs a CDN
fails here. After MathJax has typeset a page, the check fails on:

* visible raw TeX: text outside code containing ``\\(``, ``\\[`` or ``\\begin``;
* display maths whose content is wider than its box, unless the box scrolls horizontally (and
  nothing is cut off on the left, where a scroll bar cannot reach);
* an internal link to a file that does not exist, or to an anchor that its page does not have;
* an image that did not load;
* a console error, an uncaught exception or a failed request;
* on the narrative pages, a code block or a table wider than the column.

Runs when Chromium is installed at /usr/bin/chromium (``.ci/run`` installs it from the Debian
packages) and the ``playwright`` package is importable; Playwright's own browser download is not
used.
"""

from __future__ import annotations

import asyncio
import functools
import html
import http.server
import re
import threading
import time
from pathlib import Path
from urllib.parse import unquote, urljoin, urlsplit

import pytest

# One worker builds the docs once for every test that reads them (pytest-xdist).
pytestmark = pytest.mark.xdist_group("docs")

CHROMIUM = Path("/usr/bin/chromium")
if not CHROMIUM.is_file():
    pytest.skip(
        "the browser check of the docs needs Chromium at /usr/bin/chromium "
        "(apt-get install chromium, as .ci/run does)",
        allow_module_level=True,
    )
async_api = pytest.importorskip(
    "playwright.async_api", reason="the browser check of the docs needs playwright (docs extra)"
)

TIMES: dict[str, float] = {}  # seconds per page, for the report of a slow run
TABS = 3  # pages read at once (a tab waits on MathJax and images while another renders)
ARGS = [
    "--headless",
    "--no-sandbox",
    "--disable-gpu",
    "--disable-background-networking",
    "--disable-component-update",
    "--disable-sync",
    "--no-first-run",
    # offline: no host name resolves, so only this test's server at 127.0.0.1 answers
    "--host-resolver-rules=MAP * ~NOTFOUND, EXCLUDE 127.0.0.1",
]
# Pages written as prose, whose code blocks and tables must fit the column (the generated API
# pages and the highlighted sources show code lines up to the project's 100 columns).
NARRATIVE = re.compile(r"^(index|getting_started|theory|findings|cli|api|internals|guide)\.html$")

# One evaluation per page: wait for MathJax, then measure everything the check needs.
INSPECT = """
async (narrative) => {
  const timeout = (ms) => new Promise((resolve) => setTimeout(resolve, ms));
  if (document.querySelector("script[src*='mathjax']")) {
    // the script is loaded asynchronously: wait for it, then for its first typesetting
    const start = Date.now();
    while (!(window.MathJax && MathJax.startup && MathJax.startup.promise)
           && Date.now() - start < 20000) {
      await timeout(25);
    }
    if (window.MathJax && MathJax.startup) {
      await Promise.race([MathJax.startup.promise, timeout(20000)]);
    }
  }
  const images = [...document.images];
  images.forEach((img) => { img.loading = "eager"; });
  await Promise.race([
    Promise.all(images.map((img) => img.complete ? null : new Promise((resolve) => {
      img.addEventListener("load", resolve); img.addEventListener("error", resolve);
    }))),
    timeout(10000),
  ]);
  const out = {tex: [], maths: [], images: [], wide: [], links: [], ids: []};
  const skip = "pre, code, script, style, textarea, mjx-container, .highlight";
  const walker = document.createTreeWalker(document.body, NodeFilter.SHOW_TEXT);
  for (let node = walker.nextNode(); node; node = walker.nextNode()) {
    const text = node.nodeValue;
    if (!/\\\\\\(|\\\\\\[|\\\\begin/.test(text)) continue;
    const parent = node.parentElement;
    if (!parent || parent.closest(skip) || !parent.getClientRects().length) continue;
    out.tex.push(text.trim().slice(0, 80));
  }
  const scrolls = (el) => ["auto", "scroll"].includes(getComputedStyle(el).overflowX);
  for (const maths of document.querySelectorAll('mjx-container[display="true"]')) {
    // the display and the boxes around it, up to Sphinx's div.math
    const box = maths.closest("div.math") || maths;
    const label = maths.textContent.slice(0, 60);
    const parts = [maths, ...maths.querySelectorAll("mjx-math, mjx-mtable, mjx-table, mjx-mtd")];
    const leftmost = Math.min(...parts.map((el) => el.getBoundingClientRect().left));
    const left = box.getBoundingClientRect().left;
    if (leftmost < left - 1) {
      out.maths.push(`cut off on the left by ${Math.round(left - leftmost)} px: ${label}`);
    }
    for (const el of new Set([maths, box])) {
      if (el.scrollWidth > el.clientWidth + 1 && !scrolls(el)) {
        out.maths.push(`wider than its box (${el.scrollWidth} > ${el.clientWidth} px), `
          + `overflow-x ${getComputedStyle(el).overflowX}: ${label}`);
      }
    }
    if (maths.getBoundingClientRect().width > box.clientWidth + 1 && !scrolls(box)) {
      out.maths.push(`wider than the column, which does not scroll: ${label}`);
    }
  }
  for (const img of images) {
    if (!img.complete || img.naturalWidth === 0) out.images.push(img.getAttribute("src"));
  }
  if (narrative) {
    for (const el of document.querySelectorAll(".bd-article pre, .bd-article table")) {
      const column = el.closest(".bd-article").clientWidth;
      const width = el.tagName === "PRE" ? el.scrollWidth : el.getBoundingClientRect().width;
      const visible = el.tagName === "PRE" ? el.clientWidth : column;
      if (width > visible + 1 || width > column + 1) {
        out.wide.push(`${el.tagName.toLowerCase()} ${Math.round(width)} px in a column of `
          + `${column} px: ${el.textContent.trim().slice(0, 60)}`);
      }
    }
  }
  out.links = [...document.querySelectorAll("a[href]")].map((a) => a.href);
  out.ids = [...document.querySelectorAll("[id], a[name]")].map((el) => el.id || el.name);
  return out;
}
"""


class _Quiet(http.server.SimpleHTTPRequestHandler):
    def log_message(self, *args):
        pass

    def handle(self):
        try:
            super().handle()
        except (BrokenPipeError, ConnectionResetError):
            pass  # the browser left a page before one of its files was sent


@pytest.fixture(scope="module")
def site(docs_build):
    assert docs_build.returncode == 0, f"the docs build failed:\n{docs_build.stderr[-3000:]}"
    handler = functools.partial(_Quiet, directory=str(docs_build.html))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    thread = threading.Thread(target=server.serve_forever, daemon=True)
    thread.start()
    yield docs_build.html, f"http://127.0.0.1:{server.server_address[1]}/"
    server.shutdown()
    server.server_close()


def _ids_of(path: Path) -> set[str]:
    """The anchors of a page that the browser did not visit (read from its HTML)."""
    text = path.read_text(errors="replace")
    return set(re.findall(r'\b(?:id|name)="([^"]+)"', text))


def _favicon(url: str) -> bool:
    """The browser's own request for /favicon.ico, which no page of the docs asks for."""
    return urlsplit(url).path == "/favicon.ico"


def _console_error(message) -> bool:
    return message.type == "error" and not _favicon(message.location.get("url", ""))


def _failed(request) -> bool:
    """A request that failed, other than one cancelled by the page itself (net::ERR_ABORTED)."""
    return "ERR_ABORTED" not in (request.failure or "")


def _source_links(root: Path, name: str, base: str) -> list[str]:
    """The links of a highlighted source page (``_modules/``), read from its HTML."""
    text = (root / name).read_text(errors="replace")
    page = base + name
    return [urljoin(page, html.unescape(h)) for h in re.findall(r'<a [^>]*href="([^"]+)"', text)]


async def _visit(context, queue: list[str], base: str, results: dict) -> None:
    """One tab: open the pages of `queue` in turn until it is empty."""
    page = await context.new_page()
    errors: list[str] = []
    page.on("console", lambda m: _console_error(m) and errors.append(f"console: {m.text}"))
    page.on("pageerror", lambda exc: errors.append(f"exception: {exc}"))
    page.on("requestfailed", lambda r: _failed(r) and errors.append(f"failed: {r.url}"))
    page.on(
        "response",
        lambda r: r.status >= 400 and not _favicon(r.url) and errors.append(f"{r.status}: {r.url}"),
    )
    while queue:
        name = queue.pop()
        errors.clear()
        started = time.perf_counter()
        await page.goto(base + name, wait_until="domcontentloaded", timeout=60000)
        seen = await page.evaluate(INSPECT, bool(NARRATIVE.match(name)))
        # what the page's own requests reported while it was read
        found = list(errors)
        found += [f"raw TeX: {t}" for t in seen["tex"]]
        found += [f"display maths {m}" for m in seen["maths"]]
        found += [f"image did not load: {src}" for src in seen["images"]]
        found += [f"runs off the column: {w}" for w in seen["wide"]]
        results[name] = (found, set(seen["ids"]), seen["links"])
        TIMES[name] = time.perf_counter() - started
    await page.close()


async def _visit_all(pages: list[str], base: str) -> dict:
    results: dict = {}
    async with async_api.async_playwright() as p:
        browser = await p.chromium.launch(executable_path=str(CHROMIUM), args=ARGS)
        context = await browser.new_context(viewport={"width": 1280, "height": 900})
        # the theme's colour mode, set as a reader's first visit leaves it
        await context.add_init_script("localStorage.setItem('mode', 'light')")
        queue = sorted(pages, reverse=True)
        await asyncio.gather(*(_visit(context, queue, base, results) for _ in range(TABS)))
        await browser.close()
    return results


def _read_every_page(root: Path, base: str):
    """Open every page (the highlighted sources of ``_modules/``, plain code with no maths or
    images, are only read for their links); return the problems, anchors and links of each."""
    every = sorted(
        p.relative_to(root).as_posix()
        for p in root.rglob("*.html")
        if p.relative_to(root).parts[0] not in ("_sources", "_static")
    )
    pages = [name for name in every if not name.startswith("_modules/")]
    links = {name: _source_links(root, name, base) for name in every if name not in pages}
    results = asyncio.run(_visit_all(pages, base))
    problems = {name: found for name, (found, _, _) in results.items() if found}
    ids = {name: page_ids for name, (_, page_ids, _) in results.items()}
    links.update({name: page_links for name, (_, _, page_links) in results.items()})
    return every, problems, ids, links


def _broken_links(root: Path, base: str, ids, links) -> dict[str, list[str]]:
    broken: dict[str, list[str]] = {}
    for name, hrefs in links.items():
        for href in set(hrefs):
            if not href.startswith(base):
                continue
            parts = urlsplit(href)
            target = unquote(parts.path[len(urlsplit(base).path) :]) or "index.html"
            if target.endswith("/"):
                target += "index.html"
            if not (root / target).is_file():
                broken.setdefault(name, []).append(f"no file: {href}")
                continue
            anchor = unquote(parts.fragment)
            if anchor and target.endswith(".html"):
                known = ids.get(target)
                if known is None:
                    known = ids[target] = _ids_of(root / target)
                if anchor not in known:
                    broken.setdefault(name, []).append(f"no anchor #{anchor} in {target}")
    return broken


def _report(found: dict[str, list[str]]) -> str:
    lines = []
    for name, items in sorted(found.items()):
        lines.append(f"{name}:")
        lines.extend(f"    {item}" for item in sorted(set(items))[:12])
    return "\n".join(lines)


def test_every_page_reads_well_offline(site):
    root, base = site
    pages, problems, ids, links = _read_every_page(root, base)
    assert len(pages) > 50, pages  # the reference alone has a page per public name
    assert not problems, "\n" + _report(problems)
    broken = _broken_links(root, base, ids, links)
    assert not broken, "\n" + _report(broken)


BROKEN_PAGE = r"""<!DOCTYPE html>
<html><head><title>broken</title></head><body><article class="bd-article" style="width:300px">
<p>Untypeset: \(u = Kx - \hat d\)</p>
<div class="math"><mjx-container display="true"
  style="display:block; overflow:hidden; width:200px"><mjx-math
  style="display:inline-block; width:600px">wide</mjx-math></mjx-container></div>
<img src="missing.png" alt="">
<a href="nowhere.html">a missing page</a> <a href="#nowhere">a missing anchor</a>
<script>console.error("boom")</script>
</article></body></html>
"""


def test_the_check_sees_what_it_looks_for(tmp_path):
    """A page with one of each fault: the check reports each of them."""
    (tmp_path / "index.html").write_text(BROKEN_PAGE)
    handler = functools.partial(_Quiet, directory=str(tmp_path))
    server = http.server.ThreadingHTTPServer(("127.0.0.1", 0), handler)
    threading.Thread(target=server.serve_forever, daemon=True).start()
    base = f"http://127.0.0.1:{server.server_address[1]}/"
    try:
        _, problems, ids, links = _read_every_page(tmp_path, base)
        broken = _broken_links(tmp_path, base, ids, links)
    finally:
        server.shutdown()
        server.server_close()
    found = "\n".join(problems["index.html"])
    assert "raw TeX: Untypeset: \\(u = Kx - \\hat d\\)" in found
    assert "display maths wider than its box (" in found and "overflow-x hidden" in found
    assert "image did not load: missing.png" in found
    assert "console: boom" in found
    assert "404: " + base + "missing.png" in found
    assert sorted(broken["index.html"]) == [
        "no anchor #nowhere in index.html",
        f"no file: {base}nowhere.html",
    ]
