"""`npr diff`: frames paired by path, measured, listed; the exit code CI reads."""

from __future__ import annotations

import json
import re
import shutil
import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
from browser import Browser, browser_problem
from cliutil import one_error_line, run
from review_helpers import disc_frame, fake_batch, save_png

from nprcli.review.ssim import ssim


def _folder(root: Path, n: int = 4, size: int = 40) -> Path:
    for k in range(n):
        save_png(disc_frame(size, k, n), root / "mesh" / "toon" / f"frame_{k:04d}.png")
    return root


def _load(p: Path) -> np.ndarray:
    from PIL import Image

    return np.asarray(Image.open(p).convert("RGBA")).copy()


def _report(out: Path) -> dict:
    return json.loads((out / "diff.json").read_text())


@pytest.mark.slow
def test_identical_folders_exit_0_as_a_process(tmp_path):
    a = _folder(tmp_path / "a")
    b = tmp_path / "b"
    shutil.copytree(a, b)
    res = subprocess.run([sys.executable, "-m", "nprcli", "diff", str(a), str(b), "-o", str(tmp_path / "r")],
                         capture_output=True, text=True)
    assert res.returncode == 0, res.stderr
    assert "4 identical" in res.stderr
    rep = _report(tmp_path / "r")
    assert rep["ok"] and rep["counts"]["same"] == 4 and not rep["failing"]
    assert (tmp_path / "r" / "index.html").is_file()
    assert not list((tmp_path / "r" / "frames").iterdir())       # nothing to show, nothing copied


def test_the_same_pixels_in_other_bytes_are_identical(tmp_path):
    from PIL import Image

    a = _folder(tmp_path / "a", n=2)
    for k in range(2):                                  # re-encoded: other bytes, the same pixels
        src = a / "mesh" / "toon" / f"frame_{k:04d}.png"
        dst = tmp_path / "b" / "mesh" / "toon" / src.name
        dst.parent.mkdir(parents=True, exist_ok=True)
        Image.open(src).save(dst, compress_level=9, optimize=True)
        assert dst.read_bytes() != src.read_bytes()
    res = run(["diff", str(a), str(tmp_path / "b"), "-o", str(tmp_path / "r"), "--threshold", "0",
               "--pixel-threshold", "0"])
    assert res.exit_code == 0, res.output
    frames = _report(tmp_path / "r")["frames"]
    assert [f["status"] for f in frames] == ["same", "same"]
    assert all(f["ssim"] == 1.0 and f["mean"] == 0.0 for f in frames)


def test_one_changed_frame_exits_1_names_it_and_maps_where(tmp_path):
    a = _folder(tmp_path / "a")
    b = tmp_path / "b"
    shutil.copytree(a, b)
    changed = b / "mesh" / "toon" / "frame_0002.png"
    img = _load(changed)
    img[5:15, 20:32] = (255, 0, 0, 255)                 # 120 pixels of 1600 (7.5 %)
    save_png(img, changed)
    res = run(["diff", str(a), str(b), "-o", str(tmp_path / "r")])
    assert res.exit_code == 1, res.output
    fail_lines = [ln for ln in res.output.splitlines() if ln.startswith("FAIL")]
    assert len(fail_lines) == 1 and "mesh/toon/frame_0002.png" in fail_lines[0]
    rep = _report(tmp_path / "r")
    assert rep["failing"] == ["mesh/toon/frame_0002.png"]
    fr = rep["frames"][0]
    assert fr["status"] == "over"
    # the red block over the dark disc and white: every pixel of it differs by more than 10 %
    assert fr["over"] == pytest.approx(120 / 1600)
    assert fr["box"] == [20, 5, 31, 14]
    assert 0.0 < fr["ssim"] < 1.0
    # the heat map: warm colours exactly where the frames differ, a blue box around them, grey elsewhere
    heat = _load(tmp_path / "r" / fr["report_files"]["diff"])[..., :3].astype(int)
    warm = heat[..., 0] - heat[..., 2] > 30
    ys, xs = np.nonzero(warm)
    assert (xs.min(), ys.min(), xs.max(), ys.max()) == (20, 5, 31, 14)
    assert warm.sum() == 120
    blue = heat[..., 2] - heat[..., 0] > 100
    ys, xs = np.nonzero(blue)
    assert xs.min() < 20 and xs.max() > 31 and ys.max() > 14 and not blue[5:15, 20:32].any()
    rest = ~warm & ~blue
    assert np.array_equal(heat[..., 0][rest], heat[..., 1][rest])
    for k in ("old", "new"):
        assert (tmp_path / "r" / fr["report_files"][k]).is_file()


def test_within_the_threshold_passes_and_a_fraction_or_percent_moves_it(tmp_path):
    a = _folder(tmp_path / "a", n=1)
    b = tmp_path / "b"
    shutil.copytree(a, b)
    p = b / "mesh" / "toon" / "frame_0000.png"
    img = _load(p)
    img[0, 0:8] = (0, 0, 0, 255)                       # 8 of 1600 pixels: 0.5 %
    save_png(img, p)
    res = run(["diff", str(a), str(b), "-o", str(tmp_path / "r"), "--threshold", "1%"])
    assert res.exit_code == 0, res.output
    fr = _report(tmp_path / "r")["frames"][0]
    assert fr["status"] == "within" and fr["box"] == [0, 0, 7, 0]
    res = run(["diff", str(a), str(b), "-o", str(tmp_path / "r"), "--threshold", "0.004"])
    assert res.exit_code == 1
    # a change smaller than the pixel threshold counts for no pixel
    img = _load(a / "mesh" / "toon" / "frame_0000.png")
    img[..., :3] = np.clip(img[..., :3].astype(int) + 10, 0, 255).astype(np.uint8)   # 10/255 < 10 %
    save_png(img, p)
    res = run(["diff", str(a), str(b), "-o", str(tmp_path / "r"), "--threshold", "0"])
    assert res.exit_code == 0, res.output
    assert _report(tmp_path / "r")["frames"][0]["over"] == 0.0
    res = run(["diff", str(a), str(b), "-o", str(tmp_path / "r"), "--threshold", "0", "--pixel-threshold", "0"])
    assert res.exit_code == 1
    # a pixel's difference is its largest channel's: 30/255 in blue alone is over 10 %
    img = _load(a / "mesh" / "toon" / "frame_0000.png")
    img[0, 0:4, 2] = np.where(img[0, 0:4, 2] > 128, img[0, 0:4, 2] - 30, img[0, 0:4, 2] + 30)
    save_png(img, p)
    res = run(["diff", str(a), str(b), "-o", str(tmp_path / "r"), "--threshold", "0"])
    assert res.exit_code == 1, res.output
    fr = _report(tmp_path / "r")["frames"][0]
    assert fr["max"] == pytest.approx(30 / 255, abs=1e-6) and fr["over"] == pytest.approx(4 / 1600)
    assert fr["mean"] == pytest.approx(4 * 30 / 255 / 1600, abs=1e-6)
    # a change under the pixel threshold: no pixel over it, so a paler box marks where pixels differ
    img = _load(a / "mesh" / "toon" / "frame_0000.png")
    img[30, 30:33, :3] = np.where(img[30, 30:33, :3] > 128, img[30, 30:33, :3] - 10, img[30, 30:33, :3] + 10)
    save_png(img, p)
    assert run(["diff", str(a), str(b), "-o", str(tmp_path / "r")]).exit_code == 0
    fr = _report(tmp_path / "r")["frames"][0]
    assert fr["status"] == "within" and fr["over"] == 0.0 and fr["box"] is None
    heat = _load(tmp_path / "r" / fr["report_files"]["diff"])[..., :3].astype(int)
    pale = np.all(np.abs(heat - (150, 185, 245)) <= 1, axis=2)
    ys, xs = np.nonzero(pale)
    assert xs.min() < 30 and xs.max() > 32 and ys.min() < 30 and ys.max() > 30 and not pale[30, 30:33].any()


def test_missing_and_new_frames_are_listed(tmp_path):
    a = _folder(tmp_path / "a")
    b = tmp_path / "b"
    shutil.copytree(a, b)
    (b / "mesh" / "toon" / "frame_0003.png").unlink()
    save_png(disc_frame(40, 0, 1), b / "other" / "toon" / "frame_0000.png")
    res = run(["diff", str(a), str(b), "-o", str(tmp_path / "r")])
    assert res.exit_code == 1, res.output
    assert "FAIL mesh/toon/frame_0003.png: only in OLD" in res.output
    assert "new  other/toon/frame_0000.png" in res.output
    rep = _report(tmp_path / "r")
    status = {f["name"]: f["status"] for f in rep["frames"]}
    assert status["mesh/toon/frame_0003.png"] == "missing" and status["other/toon/frame_0000.png"] == "new"
    assert rep["failing"] == ["mesh/toon/frame_0003.png"]
    # new frames alone pass, unless asked otherwise
    shutil.copy(a / "mesh" / "toon" / "frame_0003.png", b / "mesh" / "toon" / "frame_0003.png")
    assert run(["diff", str(a), str(b), "-o", str(tmp_path / "r")]).exit_code == 0
    res = run(["diff", str(a), str(b), "-o", str(tmp_path / "r"), "--fail-on-new"])
    assert res.exit_code == 1 and "FAIL other/toon/frame_0000.png" in res.output


def test_frames_of_another_size_fail_with_both_sizes(tmp_path):
    a = _folder(tmp_path / "a", n=1)
    save_png(disc_frame(48, 0, 1), tmp_path / "b" / "mesh" / "toon" / "frame_0000.png")
    res = run(["diff", str(a), str(tmp_path / "b"), "-o", str(tmp_path / "r")])
    assert res.exit_code == 1
    assert "differ in size: old 40x40, new 48x48" in res.output
    assert _report(tmp_path / "r")["frames"][0]["status"] == "size"


def test_a_change_of_alpha_alone_counts(tmp_path):
    a = tmp_path / "a" / "f.png"
    b = tmp_path / "b" / "f.png"
    img = disc_frame(20, 0, 1, transparent=True)
    save_png(img, a)
    img2 = img.copy()
    img2[img2[..., 3] == 0] = (0, 0, 0, 0)          # invisible colour change: not a difference
    save_png(img2, b)
    assert run(["diff", str(a.parent), str(b.parent), "-o", str(tmp_path / "r"), "--threshold", "0"]).exit_code == 0
    img2[0, 0] = (255, 255, 255, 255)                # white over white, but now opaque: alpha differs
    save_png(img2, b)
    assert run(["diff", str(a.parent), str(b.parent), "-o", str(tmp_path / "r"), "--threshold", "0"]).exit_code == 1


def test_batch_reports_compare_their_frames_and_a_failed_one_fails(tmp_path):
    ra = fake_batch(tmp_path / "a", ["m/ball.obj"], ["toon", "lines"], frames=2)
    rb = fake_batch(tmp_path / "b", ["m/ball.obj"], ["toon", "lines"], frames=2,
                    failed={("m/ball.obj", "lines"): "cannot read mesh, in m/ball.obj"})
    res = run(["diff", str(ra), str(rb), "-o", str(tmp_path / "r")])
    assert res.exit_code == 1, res.output
    rep = _report(tmp_path / "r")
    st = {f["name"]: f["status"] for f in rep["frames"]}
    assert st == {"ball/toon/frame_0000.png": "same", "ball/toon/frame_0001.png": "same",
                  "ball/lines/frame_0000.png": "failed", "ball/lines/frame_0001.png": "failed"}
    assert "failed in the batch: cannot read mesh" in res.output


def test_bad_input_is_one_line_and_exit_2(tmp_path):
    a = _folder(tmp_path / "a", n=1)
    res = run(["diff", str(a), str(tmp_path / "nope"), "-o", str(tmp_path / "r")])
    assert res.exit_code == 2 and "nope" in one_error_line(res)
    (tmp_path / "x.json").write_text("{}")
    res = run(["diff", str(a), str(tmp_path / "x.json"), "-o", str(tmp_path / "r")])
    assert res.exit_code == 2 and "not a batch report" in one_error_line(res)
    res = run(["diff", str(a), str(a), "--threshold", "2"])
    assert res.exit_code == 2 and "--threshold" in one_error_line(res)
    (tmp_path / "e1").mkdir()
    (tmp_path / "e2").mkdir()
    res = run(["diff", str(tmp_path / "e1"), str(tmp_path / "e2"), "-o", str(tmp_path / "r")])
    assert res.exit_code == 2 and "no frames" in one_error_line(res)


def test_a_report_inside_new_is_not_compared(tmp_path):
    a = _folder(tmp_path / "a", n=2)
    b = tmp_path / "b"
    shutil.copytree(a, b)
    save_png(disc_frame(40, 0, 1), b / "npr-gallery" / "strip.png")       # the gallery page's images
    for _ in range(2):                                     # the second run finds the first's report in b/
        res = run(["diff", str(a), str(b), "-o", str(b / "diff")])
        assert res.exit_code == 0, res.output
        assert "2 frames" in res.output


def test_ssim_is_one_for_equal_images_and_falls_with_noise():
    rng = np.random.default_rng(7)
    img = (rng.random((48, 64)) * 255).astype(np.float32)
    assert ssim(img, img) == pytest.approx(1.0)
    noisy = np.clip(img + rng.normal(0, 20, img.shape), 0, 255)
    noisier = np.clip(img + rng.normal(0, 60, img.shape), 0, 255)
    assert 1.0 > ssim(img, noisy) > ssim(img, noisier) > 0.0
    assert ssim(img, noisy) == pytest.approx(ssim(noisy, img))


def test_ssim_matches_scikit_image():
    metrics = pytest.importorskip("skimage.metrics", reason="scikit-image is the reference SSIM (test extra)")
    rng = np.random.default_rng(3)
    a = disc_frame(64, 1, 5)[..., 0].astype(np.float64)
    b = np.clip(a + rng.normal(0, 25, a.shape), 0, 255)
    ref = metrics.structural_similarity(a, b, data_range=255, gaussian_weights=True, sigma=1.5,
                                        use_sample_covariance=False)
    assert ssim(a, b) == pytest.approx(ref, abs=1e-9)


NASTY = 'x <img src=y onerror="window.pwned=2">&amp;\'#1?</script><script>window.pwned=1</script>'


@pytest.mark.slow
def test_report_page_in_a_browser(tmp_path):
    """The report from a file:// URL: every image decodes, no console error, failing frames
    first, names shown as text, the filter and "failing only" hide what they should, and
    "hold to see old" shows the old frame in the new one's place."""
    problem = browser_problem()
    if problem:
        pytest.skip(problem)
    a = _folder(tmp_path / "a")
    _folder(tmp_path / "a" / NASTY, n=1)
    b = tmp_path / "b"
    shutil.copytree(a, b)
    for name, rect in (("frame_0001.png", (slice(2, 6), slice(2, 6))),         # 16 of 1600 px: 1 %, over
                       ("frame_0002.png", (slice(5, 15), slice(20, 32)))):       # 7.5 %: the worst, first
        p = b / "mesh" / "toon" / name
        img = _load(p)
        img[rect] = (255, 0, 0, 255)
        save_png(img, p)
    (b / "mesh" / "toon" / "frame_0003.png").unlink()
    nasty = b / NASTY / "mesh" / "toon" / "frame_0000.png"
    img = _load(nasty)
    img[0:2, 0:2] = (0, 200, 0, 255)                   # 4 of 1600 px: within 0.5 %
    save_png(img, nasty)
    save_png(disc_frame(40, 1, 3), b / "extra" / "frame_0000.png")
    out = tmp_path / "r"
    res = run(["diff", str(a), str(b), "-o", str(out), "--threshold", "0.5%"])
    assert res.exit_code == 1, res.output
    with Browser(width=1280, height=900) as br:
        page = br.new_page()
        page.open((out / "index.html").resolve().as_uri())
        assert page.eval("window.pwned === undefined")
        decoded = page.eval("""(async () => {
            const out = {};
            for (const i of document.images) {
                i.loading = "eager";
                try { await i.decode(); out[i.getAttribute("src")] = i.naturalWidth; }
                catch (e) { out[i.getAttribute("src")] = -1; }
            }
            return out; })()""", timeout=60)
        assert decoded and all(w == 40 for w in decoded.values()), decoded
        # old + new + heat map of the two changed frames and the nasty one, old of the missing one, new of the new one
        assert len(decoded) == 3 * 3 + 1 + 1
        links = page.eval("[...document.querySelectorAll('[src], [href]')]"
                         ".map(e => e.getAttribute('src') || e.getAttribute('href'))")
        assert links and not [u for u in links if re.match(r"([a-z][a-z0-9+.-]*:|//)", u, re.I)], links
        order = page.eval("[...document.querySelectorAll('article.frame .name')].map(e => e.textContent)")
        assert order[:3] == ["mesh/toon/frame_0002.png", "mesh/toon/frame_0001.png", "mesh/toon/frame_0003.png"]
        assert order[3] == "extra/frame_0000.png" and order[4] == f"{NASTY}/mesh/toon/frame_0000.png"
        assert page.eval("document.getElementById('verdict').textContent") == "FAIL"
        page.eval("(() => { const i = document.getElementById('f-name'); i.value = '0002'; nprDiff.filter(); })()")
        assert page.eval("[...document.querySelectorAll('article.frame')].filter(a => a.checkVisibility())"
                         ".map(a => a.querySelector('.name').textContent)") == ["mesh/toon/frame_0002.png"]
        page.eval("(() => { document.getElementById('f-name').value = ''; document.getElementById('f-failing').click();"
                  " })()")
        assert page.eval("[...document.querySelectorAll('article.frame')].filter(a => a.checkVisibility()).length") == 3
        flip = "document.querySelector('article.frame button.flip')"
        new_src = page.eval(f"{flip}.closest('figure').querySelector('img').getAttribute('src')")
        page.eval(f"{flip}.dispatchEvent(new PointerEvent('pointerdown'))")
        old_src = page.eval(f"{flip}.closest('figure').querySelector('img').getAttribute('src')")
        assert old_src != new_src and old_src.endswith("-old.png")
        page.eval(f"{flip}.dispatchEvent(new PointerEvent('pointerup'))")
        assert page.eval(f"{flip}.closest('figure').querySelector('img').getAttribute('src')") == new_src
        assert page.console == []
        page.close()
