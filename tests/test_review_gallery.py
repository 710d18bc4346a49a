"""The gallery page (`npr batch --html`, `npr gallery --html`): what a reviewer's browser
shows, checked in headless Chromium from a file:// URL."""

from __future__ import annotations

import io
import json
import os
import re
import time
from pathlib import Path

import numpy as np
import pytest
from browser import Browser, browser_problem
from cliutil import one_error_line, run
from review_helpers import fake_batch

from nprcli.review import collect_reports, write_gallery_page

NASTY = 'a <img src=x onerror="window.pwned=2">"&amp;\'#1?</script><script>window.pwned=1</script>'


@pytest.fixture(scope="module")
def browser():
    problem = browser_problem()
    if problem:
        pytest.skip(problem)
    with Browser(width=1280, height=900) as b:
        yield b


@pytest.fixture
def opened(browser):
    """``open(path)``: a new tab showing the page at ``path`` (closed after the test)."""
    pages = []

    def open_(path: Path):
        page = browser.new_page()
        pages.append(page)
        page.open(path.resolve().as_uri())
        return page

    yield open_
    for p in pages:
        p.close()


def _decode_all(page) -> dict:
    """Every <img> of the page loaded eagerly and decoded: {src: naturalWidth} of each."""
    return page.eval("""(async () => {
        if (window.nprGallery) nprGallery.loadAll();
        const imgs = [...document.images];
        const out = {};
        for (const i of imgs) {
            try { await i.decode(); out[i.getAttribute("src")] = i.naturalWidth; }
            catch (e) { out[i.getAttribute("src")] = -1; }
        }
        return out;
    })()""", timeout=60)


def _visible(page, selector: str) -> int:
    return page.eval(f"[...document.querySelectorAll({json.dumps(selector)})]"
                     ".filter(e => e.checkVisibility()).length")


def _write(tmp_path, meshes, styles, **kw) -> Path:
    report = fake_batch(tmp_path / "out", meshes, styles, **kw)
    write_gallery_page(collect_reports([report]), tmp_path / "out")
    return tmp_path / "out" / "index.html"


def test_the_page_escapes_every_name(tmp_path):
    """A mesh name with markup in it is text on the page: no element, no script from it."""
    mesh = f"models/{NASTY}.obj"
    html = _write(tmp_path, [mesh, "models/ok.obj"], ["toon"], frames=2,
                  failed={("models/ok.obj", "toon"): f"cannot read {NASTY}"}).read_text()
    assert html.count("<script") == 2                        # the data block and the page's script
    assert "<img src=x" not in html and "window.pwned=1</script>" not in html
    data = re.search(r'<script type="application/json" id="npr-data">(.*?)</script>', html, re.S).group(1)
    assert json.loads(data)["rows"][0]["path"] == mesh


@pytest.mark.slow
def test_page_in_a_browser(tmp_path, opened):
    mesh = f"models/{NASTY}.obj"
    meshes = [mesh, "models/sphere.obj", "models/cube.obj"]
    index = _write(tmp_path, meshes, ["toon", "lines", "hatching"], frames=4, svg_styles=("lines",),
                   failed={("models/cube.obj", "hatching"): "cannot read mesh (index 8 is out of bounds), in cube.obj"})
    page = opened(index)
    assert page.console == []
    assert page.eval("window.pwned === undefined")
    assert page.eval("document.querySelector('th.rowhead .name').textContent") == Path(mesh).name
    # every thumbnail decodes, at the strip's size (4 frames side by side)
    sizes = _decode_all(page)
    assert len(sizes) == 8 and all(w == 4 * 32 for w in sizes.values()), sizes
    # nothing but the files beside the page: no server, no network
    links = page.eval("[...document.querySelectorAll('[src], [href]')]"
                     ".map(e => e.getAttribute('src') || e.getAttribute('href'))")
    assert links and not [u for u in links if re.match(r"([a-z][a-z0-9+.-]*:|//)", u, re.I)], links
    # the failed item shows its error
    assert "index 8 is out of bounds" in page.eval("document.querySelector('button.cell.failed').textContent")
    assert _visible(page, "button.cell") == 9

    # filters: by mesh, by style, failures only
    page.eval("(() => { const i = document.getElementById('f-mesh'); i.value = 'SPHERE';"
              " i.dispatchEvent(new Event('input')); })()")
    time.sleep(0.2)
    assert _visible(page, "tbody tr") == 1 and _visible(page, "button.cell") == 3
    assert page.eval("document.getElementById('count').textContent").startswith("3 of 9 items")
    page.eval("document.querySelector('#f-styles .chip[data-s=\"1\"]').click()")
    assert _visible(page, "button.cell") == 2
    assert _visible(page, "thead th[data-s='1']") == 0 and _visible(page, "thead th[data-s='0']") == 1
    page.eval("(() => { const i = document.getElementById('f-mesh'); i.value = '';"
              " i.dispatchEvent(new Event('input')); })()")
    time.sleep(0.2)
    assert _visible(page, "button.cell") == 6
    page.eval("document.getElementById('f-failed').click()")
    assert _visible(page, "tbody tr") == 1
    assert page.eval("[...document.querySelectorAll('tbody tr')].filter(r => r.checkVisibility())"
                     ".map(r => r.querySelector('.name').textContent)") == ["cube.obj"]
    page.eval("document.getElementById('f-failed').click()")
    page.eval("document.querySelector('#f-styles .chip[data-s=\"1\"]').click()")
    assert _visible(page, "button.cell") == 9

    # scrubbing: the pointer at the right end of an item shows its last frame
    k = page.eval("""(() => {
        const b = document.querySelector('tr[data-r="1"] td[data-s="0"] button.cell');
        const r = b.getBoundingClientRect();
        b.dispatchEvent(new PointerEvent('pointermove', {clientX: r.right - 2, clientY: r.top + 5, bubbles: true}));
        return b.style.getPropertyValue('--k');
    })()""")
    assert k.strip() == "3"

    # the viewer: the full frame, its SVG side by side, the sidecar's settings
    cell = page.eval("[...document.querySelectorAll('button.cell img')].find(i => i.alt"
                     ".startsWith('sphere.obj · lines')).closest('button').dataset.c")
    page.eval(f"nprGallery.open({cell}, 2)")
    page.eval("document.querySelector('#v-mode [data-mode=both]').click()")
    shown = page.eval("""(async () => {
        const imgs = [...document.querySelectorAll('#v-stage img')];
        for (const i of imgs) await i.decode();
        return imgs.map(i => [i.getAttribute('src'), i.naturalWidth]);
    })()""")
    assert shown == [["sphere/lines/frame_0002.png", 32], ["sphere/lines/frame_0002.svg", 32]]
    side = page.eval("document.getElementById('v-side').innerText")
    for text in ("PARAMETERS", "bands", "CAMERA", "3.1", "render 0.010 s, encode 0.002 s", "sidecar JSON",
                 "azimuth", "180", "test renderer"):
        assert text in side, text
    page.eval("document.getElementById('viewer').dispatchEvent(new KeyboardEvent('keydown', {key: 'ArrowRight'}))")
    assert page.eval("document.querySelector('#v-stage img').getAttribute('src')") == "sphere/lines/frame_0003.png"
    assert page.eval("location.hash") == f"#item={cell}&frame=3"
    # a failed item's frame says why
    bad = page.eval("document.querySelector('button.cell.failed').dataset.c")
    page.eval(f"nprGallery.open({bad}, 0)")
    assert "index 8 is out of bounds" in page.eval("document.getElementById('v-stage').textContent")
    assert page.console == []


@pytest.mark.slow
def test_screenshot_shows_the_grid(tmp_path, opened):
    """Measured on the screenshot: each thumbnail is drawn where the page lays it out and
    looks like the frame it stands for; the failed item is drawn in its red tint."""
    from PIL import Image

    index = _write(tmp_path, ["m/one.obj", "m/two.obj"], ["toon", "lines"], frames=3, size=64,
                   failed={("m/two.obj", "lines"): "boom"})
    page = opened(index)
    _decode_all(page)
    boxes = page.eval("""[...document.querySelectorAll('button.cell')].map(b => {
        const r = (b.querySelector('.strip') || b).getBoundingClientRect();
        return [b.dataset.c, Math.round(r.left), Math.round(r.top), Math.round(r.width), Math.round(r.height),
                b.classList.contains('failed')];
    })""")
    shot = np.asarray(Image.open(io.BytesIO(page.screenshot())).convert("RGB")).astype(np.int32)
    assert shot.shape[1] == 1280
    frames = {c: np.asarray(Image.open(tmp_path / "out" / f"{c[0]}/{c[1]}/frame_0000.png").convert("RGB"))
              for c in [("one", "toon"), ("one", "lines"), ("two", "toon")]}
    labels = [("one", "toon"), ("one", "lines"), ("two", "toon"), ("two", "lines")]
    for (_cid, x, y, w, h, failed), key in zip(boxes, labels):
        crop = shot[y + 2:y + h - 2, x + 2:x + w - 2]
        if failed:
            # the error tint (#fdecea) fills the tile, apart from the text
            tint = np.all(np.abs(crop - np.array([253, 236, 234])) <= 3, axis=2).mean()
            assert tint > 0.6, tint
            continue
        assert (w, h) == (64, 64)
        want = frames[key][2:-2, 2:-2].astype(np.int32)
        assert np.abs(crop - want).mean() < 6.0, key
    # the header is drawn above the grid (dark text on white)
    top = shot[: boxes[0][2] - 40]
    assert (top.sum(axis=2) < 200).mean() > 0.002


@pytest.mark.slow
def test_a_thousand_items_load_under_a_second(tmp_path, browser, opened):
    """1,000 items (100 meshes x 10 styles): the page loads in under a second, and only
    the thumbnails in view are fetched (lazy loading).

    The load is timed twice, each the best of three fresh tabs: the load event's wall time,
    and the CPU time the page's main thread spent to get there. The CPU time must stay well
    under a second always; the wall time must be under a second unless other processes
    oversubscribe the machine's cores (its load average over the cores above 1.5: a shared
    CI machine), where it measures them rather than the page and is only reported."""
    meshes = [f"m/mesh{i:03d}.obj" for i in range(100)]
    styles = [f"style{j}" for j in range(10)]
    index = _write(tmp_path, meshes, styles, frames=1, size=96)
    assert index.stat().st_size < 800_000
    walls, cpus = [], []
    for _ in range(3):
        tab = browser.new_page(thread_time=True)
        before = tab.metrics()["ThreadTime"]
        tab.open(index.resolve().as_uri())
        cpus.append(tab.metrics()["ThreadTime"] - before)
        walls.append(tab.eval("performance.getEntriesByType('navigation')[0].loadEventEnd") / 1000.0)
        tab.close()
        if min(walls) < 1.0 and min(cpus) < 0.8:
            break
    busy = os.getloadavg()[0] / (os.cpu_count() or 1)
    said = f"load event {min(walls) * 1000:.0f} ms, main thread {min(cpus) * 1000:.0f} ms CPU, load {busy:.1f} per core"
    print(said)
    assert min(cpus) < 0.8, said
    assert min(walls) < 1.0 or busy > 1.5, said
    page = opened(index)
    assert page.eval("document.querySelectorAll('button.cell').length") == 1000
    # the thumbnails in view (and a margin below) are fetched, the rest wait for a scroll
    # (the lazy loader gives the thumbnails in view their src as it sees them: wait for that
    # -- up to 2 s -- before decoding, as an <img> with no src yet cannot be decoded)
    in_view = page.eval("""(async () => {
        const inView = () => [...document.querySelectorAll('#grid img')].filter(i => {
            const r = i.getBoundingClientRect(); return r.top < innerHeight && r.bottom > 0 && r.left < innerWidth; });
        for (let k = 0; k < 100 && inView().some(i => !i.getAttribute('src')); k++)
            await new Promise(r => setTimeout(r, 20));
        const imgs = inView();
        await Promise.all(imgs.map(i => i.decode()));
        return imgs.length; })()""")
    fetched = page.eval("document.querySelectorAll('#grid img[src]').length")
    assert 20 <= in_view <= fetched < 200, (in_view, fetched)
    page.eval("document.getElementById('grid-wrap').scrollTop = 5000")
    time.sleep(0.3)
    assert page.eval("document.querySelectorAll('#grid img[src]').length") > fetched
    assert page.console == []
    page.eval("(() => { const i = document.getElementById('f-mesh'); i.value = 'mesh04';"
              " i.dispatchEvent(new Event('input')); })()")
    time.sleep(0.3)
    assert _visible(page, "button.cell") == 100


def test_strips_are_kept_while_their_frames_are(tmp_path):
    report = fake_batch(tmp_path / "out", ["m/a.obj", "m/b.obj"], ["toon"], frames=2)
    write_gallery_page(collect_reports([report]), tmp_path / "out")
    strips = sorted(p.name for p in (tmp_path / "out" / "npr-gallery").iterdir())
    assert len(strips) == 2
    before = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "out" / "npr-gallery").iterdir()}
    time.sleep(0.01)
    from review_helpers import disc_frame, save_png

    save_png(disc_frame(32, 0, 1, color=(200, 0, 0)), tmp_path / "out" / "b" / "toon" / "frame_0001.png")
    write_gallery_page(collect_reports([report]), tmp_path / "out")
    after = {p.name: p.stat().st_mtime_ns for p in (tmp_path / "out" / "npr-gallery").iterdir()}
    assert len(after) == 2
    kept = set(before) & set(after)
    assert len(kept) == 1 and before[next(iter(kept))] == after[next(iter(kept))]     # a's strip untouched


def test_gallery_of_reports_and_its_errors(tmp_path):
    report = fake_batch(tmp_path / "out", ["m/a.obj"], ["toon"], frames=2)
    res = run(["gallery", "--html", str(report), "--json", "-q"])
    assert res.exit_code == 0, res.output
    out = json.loads(res.stdout)
    assert Path(out["page"]) == tmp_path / "out" / "index.html" and out["items"] == 1
    res = run(["gallery", "--html", str(report), "--styles", "toon"])
    assert res.exit_code == 2 and "--styles applies when rendering meshes" in one_error_line(res)
    res = run(["gallery", "a.obj", "b.obj"])
    assert res.exit_code == 2 and "add --html" in one_error_line(res)
    res = run(["gallery", "a.obj", "--frames", "3"])
    assert res.exit_code == 2 and "--frames applies to --html" in one_error_line(res)
    (tmp_path / "bad.json").write_text("[1, 2]")
    res = run(["gallery", "--html", str(tmp_path / "bad.json")])
    assert res.exit_code == 2 and "not a batch report" in one_error_line(res)


def test_html_with_a_shard_is_refused_before_rendering(tmp_path, sphere_path):
    res = run(["batch", str(sphere_path), "--style", "toon", "--html", "--shard", "1/2", "-o", str(tmp_path / "o")])
    assert res.exit_code == 2 and "npr gallery --html" in one_error_line(res)
    assert not (tmp_path / "o").exists()


@pytest.mark.gl
def test_batch_html_renders_frames_svgs_and_page(tmp_path, sphere_path):
    """A real batch: line-style frames carry their SVG (in the record, checked by --resume),
    the page shows every item; a broken mesh's items are failed on the page."""
    broken = tmp_path / "broken.obj"
    broken.write_text("v 0 0 0\nv 1 0 0\nf 1 2 9\n")
    out = tmp_path / "o"
    res = run(["gallery", str(sphere_path), str(broken), "--styles", "toon,lines", "--frames", "2",
               "--size", "48x48", "--html", "-o", str(out), "--workers", "0", "-q"])
    assert res.exit_code == 1, res.output                  # the broken mesh failed
    svg = out / "sphere" / "lines" / "frame_0001.svg"
    assert svg.is_file() and not (out / "sphere" / "toon" / "frame_0001.svg").exists()
    from nprcli.svg import svg_polylines

    assert len(svg_polylines(svg.read_text())) >= 1
    rec = json.loads((out / "sphere" / "lines" / "frame_0001.png.json").read_text())["batch"]
    import hashlib

    assert rec["svg_sha256"] == hashlib.sha256(svg.read_bytes()).hexdigest()
    html = (out / "index.html").read_text()
    data = json.loads(re.search(r'id="npr-data">(.*?)</script>', html, re.S).group(1))
    by = {(data["meshes"][c["mesh"]]["label"], c["style"]): c for c in data["cells"]}
    lines = by[("sphere.obj", "lines")]
    assert lines["dir"] == "sphere/lines" and lines["frames"][1]["n"] == "frame_0001.png" and lines["frames"][1]["v"]
    assert "v" not in by[("sphere.obj", "toon")]["frames"][1]
    assert all(f["s"] == "failed" and "cannot read" in f["x"] for f in by[("broken.obj", "toon")]["frames"])
    # --resume keeps every frame; a deleted SVG redoes its frame only
    svg.unlink()
    res = run(["gallery", str(sphere_path), "--styles", "toon,lines", "--frames", "2", "--size", "48x48",
               "--html", "-o", str(out), "--workers", "0", "--resume", "--json", "-q"])
    assert res.exit_code == 0, res.output
    rep = json.loads((out / "batch-report.json").read_text())
    assert rep["rendered"] == 1 and rep["skipped"] == 3
    assert svg.is_file()
