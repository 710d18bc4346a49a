// npr gallery page: scrubbing, filters, the viewer. Values from the data block go into the
// document through textContent and attributes only (never as markup).
(function () {
  "use strict";
  var data = JSON.parse(document.getElementById("npr-data").textContent);
  var $ = function (id) { return document.getElementById(id); };
  var grid = $("grid");
  function el(tag, cls, text) {
    var e = document.createElement(tag);
    if (cls) e.className = cls;
    if (text !== undefined && text !== null) e.textContent = String(text);
    return e;
  }
  var head = $("top");

  // the grid scrolls inside the window below the header: its height, once the page is laid
  // out (reading it before would force a layout of the whole grid ahead of the browser's
  // own), set on the grid's box alone (a property on :root would restyle every element)
  var wrap = $("grid-wrap");
  function setHeadHeight() {
    if (wrap) wrap.style.maxHeight = "calc(100vh - " + head.offsetHeight + "px - 24px)";
  }
  requestAnimationFrame(setHeadHeight);
  window.addEventListener("resize", setHeadHeight);

  // a frame as the data block stores it (short keys: see gallery_page.py) -> an object
  function encodePath(p) { return p.split("/").map(encodeURIComponent).join("/"); }
  function frames(c) {
    if (!c._frames) {
      c._frames = c.frames.map(function (f) {
        var ok = !f.s || f.s === "skipped";
        var src = ok ? c.base + encodePath(f.n) : null;
        return {
          frame: f.k, name: (c.dir ? c.dir + "/" : "") + f.n, status: f.s || "rendered", error: f.x || null,
          src: src, svg: ok && f.v ? src.replace(/\.[^./]*$/, ".svg") : null, json: ok && f.j ? src + ".json" : null,
          azimuth: f.a === undefined ? null : f.a, elevation: f.e === undefined ? null : f.e,
          seconds: f.t ? { render: f.t[0], encode: f.t[1] } : null, warnings: f.w || null
        };
      });
    }
    return c._frames;
  }

  // ---------------------------------------------------------------- thumbnails, loaded as they come into view
  // (the browser's own lazy loading fetches far below the window: hundreds of strips on a big page)
  function loadThumb(img) {
    if (img.dataset.src && !img.getAttribute("src")) img.setAttribute("src", img.dataset.src);
  }
  var thumbs = grid ? grid.querySelectorAll("img[data-src]") : [];
  if ("IntersectionObserver" in window) {
    var io = new IntersectionObserver(function (entries) {
      entries.forEach(function (e) {
        if (e.isIntersecting) { loadThumb(e.target); io.unobserve(e.target); }
      });
    }, { root: document.getElementById("grid-wrap"), rootMargin: "200px" });
    Array.prototype.forEach.call(thumbs, function (img) { io.observe(img); });
  } else {
    Array.prototype.forEach.call(thumbs, loadThumb);
  }

  // ---------------------------------------------------------------- scrubbing a strip
  function scrub(btn, ev) {
    var c = data.cells[+btn.dataset.c];
    if (!c || !c.strip || c.frames.length < 2) return;
    var r = btn.getBoundingClientRect();
    var k = Math.floor((ev.clientX - r.left) / Math.max(1, r.width) * c.frames.length);
    k = Math.max(0, Math.min(c.frames.length - 1, k));
    btn.style.setProperty("--k", k);
    btn.dataset.k = k;
    if (!btn.querySelector(".scrub")) {            // the position bar and frame count, made on first use
      btn.appendChild(el("span", "scrub"));
      if (!btn.querySelector(".badge")) btn.appendChild(el("span", "badge frames"));
    }
    var badge = btn.querySelector(".badge.frames");
    if (badge) badge.textContent = (k + 1) + " / " + c.frames.length;
  }
  if (grid) {
    grid.addEventListener("pointermove", function (ev) {
      var btn = ev.target.closest && ev.target.closest("button.cell");
      if (btn) scrub(btn, ev);
    });
    grid.addEventListener("pointerout", function (ev) {
      var btn = ev.target.closest && ev.target.closest("button.cell");
      if (btn && !btn.contains(ev.relatedTarget)) { btn.style.removeProperty("--k"); delete btn.dataset.k; }
    });
    grid.addEventListener("click", function (ev) {
      var btn = ev.target.closest && ev.target.closest("button.cell");
      if (btn) openViewer(+btn.dataset.c, +(btn.dataset.k || 0));
    });
  }

  // ---------------------------------------------------------------- filters
  var meshInput = $("f-mesh"), failedBox = $("f-failed"), countEl = $("count");
  var colStyle = null;                 // made when a style is first hidden (a new sheet restyles the page)
  var hiddenCols = {};
  var rowsEl = grid ? Array.prototype.slice.call(grid.tBodies[0].rows) : [];
  var rowText = data.rows.map(function (r) { return ((r.job || "") + " " + r.label + " " + r.path).toLowerCase(); });

  function applyFilter() {
    var q = (meshInput.value || "").trim().toLowerCase();
    var words = q ? q.split(/\s+/) : [];
    var onlyFailed = failedBox.checked;
    var rules = [];
    Object.keys(hiddenCols).forEach(function (s) {
      if (hiddenCols[s]) rules.push('table.grid [data-s="' + (+s) + '"]');
    });
    if (rules.length && !colStyle) { colStyle = document.createElement("style"); document.head.appendChild(colStyle); }
    if (colStyle) colStyle.textContent = rules.length ? rules.join(",") + "{display:none}" : "";
    var items = 0, rowsShown = 0;
    rowsEl.forEach(function (tr) {
      var r = +tr.dataset.r;
      var show = words.every(function (w) { return rowText[r].indexOf(w) >= 0; });
      var n = 0, bad = 0;
      if (show) {
        Array.prototype.forEach.call(tr.querySelectorAll("td[data-s]"), function (td) {
          if (hiddenCols[td.dataset.s] || td.classList.contains("empty")) return;
          n += 1;
          if (td.dataset.bad) bad += 1;
        });
        if (onlyFailed && !bad) show = false;
        if (n === 0) show = false;
      }
      tr.hidden = !show;
      if (show) { rowsShown += 1; items += onlyFailed ? bad : n; }
    });
    countEl.textContent = items + " of " + data.cells.length + " items" +
      (rowsShown !== data.rows.length ? " (" + rowsShown + " of " + data.rows.length + " meshes)" : "");
    var none = $("none-shown");
    if (none) none.hidden = items > 0;
    if (grid) grid.hidden = items === 0;
  }
  var timer = null;
  if (meshInput) {
    meshInput.addEventListener("input", function () { clearTimeout(timer); timer = setTimeout(applyFilter, 60); });
    failedBox.addEventListener("change", applyFilter);
    Array.prototype.forEach.call(document.querySelectorAll("#f-styles .chip[data-s]"), function (chip) {
      chip.addEventListener("click", function () {
        var on = chip.getAttribute("aria-pressed") !== "true";
        chip.setAttribute("aria-pressed", on ? "true" : "false");
        hiddenCols[chip.dataset.s] = !on;
        applyFilter();
      });
    });
    var setAll = function (on) {
      Array.prototype.forEach.call(document.querySelectorAll("#f-styles .chip[data-s]"), function (chip) {
        chip.setAttribute("aria-pressed", on ? "true" : "false");
        hiddenCols[chip.dataset.s] = !on;
      });
      applyFilter();
    };
    if ($("f-all")) $("f-all").addEventListener("click", function () { setAll(true); });
    if ($("f-none")) $("f-none").addEventListener("click", function () { setAll(false); });
  }

  // ---------------------------------------------------------------- the viewer
  var dlg = $("viewer"), stage = $("v-stage"), side = $("v-side"), slider = $("v-slider");
  var cur = { cell: -1, frame: 0, mode: "png", playing: null };

  function fmt(v) {
    if (v === null || v === undefined) return "–";
    if (typeof v === "number") return Number.isInteger(v) ? String(v) : String(+v.toPrecision(5));
    if (typeof v === "boolean") return v ? "yes" : "no";
    if (Array.isArray(v)) return "[" + v.map(fmt).join(", ") + "]";
    if (typeof v === "object") return Object.keys(v).map(function (k) { return k + ": " + fmt(v[k]); }).join("; ");
    return String(v);
  }
  function section(title, pairs) {
    var keys = Object.keys(pairs).filter(function (k) { return pairs[k] !== undefined; });
    if (!keys.length) return;
    side.appendChild(el("h3", null, title));
    var dl = el("dl");
    keys.forEach(function (k) { dl.appendChild(el("dt", null, k)); dl.appendChild(el("dd", null, fmt(pairs[k]))); });
    side.appendChild(dl);
  }
  function link(parent, href, text) {
    if (!href) return;
    var a = el("a", null, text);
    a.setAttribute("href", href);
    a.setAttribute("target", "_blank");
    parent.appendChild(a);
  }
  function seconds(s) {
    if (!s) return undefined;
    return Object.keys(s).map(function (k) { return k + " " + (+s[k]).toFixed(3) + " s"; }).join(", ");
  }

  function total(fs) {
    var t = null;
    fs.forEach(function (f) {
      if (!f.seconds) return;
      t = t || { render: 0, encode: 0 };
      t.render += f.seconds.render; t.encode += f.seconds.encode;
    });
    return t;
  }

  function showFrame() {
    var c = data.cells[cur.cell], fs = frames(c), f = fs[cur.frame];
    var mode = cur.mode;
    if (mode !== "png" && !f.svg) mode = "png";
    Array.prototype.forEach.call(document.querySelectorAll("#v-mode .btn"), function (b) {
      b.setAttribute("aria-pressed", b.dataset.mode === mode ? "true" : "false");
      b.disabled = b.dataset.mode !== "png" && !fs.some(function (x) { return x.svg; });
    });
    stage.textContent = "";
    stage.classList.toggle("two", mode === "both");
    if (!f.src) {
      stage.appendChild(el("div", "v-error", "frame " + f.frame + " " + f.status + (f.error ? ": " + f.error : "")));
    } else {
      if (mode === "png" || mode === "both") {
        var img = el("img");
        img.setAttribute("src", f.src);
        img.setAttribute("alt", data.meshes[c.mesh].label + " · " + c.style + " · frame " + f.frame);
        stage.appendChild(img);
      }
      if ((mode === "svg" || mode === "both") && f.svg) {
        var svg = el("img");
        svg.setAttribute("src", f.svg);
        svg.setAttribute("alt", "SVG of frame " + f.frame);
        stage.appendChild(svg);
      }
    }
    slider.max = String(fs.length - 1);
    slider.value = String(cur.frame);
    var info = "frame " + f.frame + " (" + (cur.frame + 1) + " of " + fs.length + ")";
    if (f.azimuth !== null && f.azimuth !== undefined) info += " · azimuth " + fmt(f.azimuth) + "°";
    if (f.elevation !== null && f.elevation !== undefined) info += " · elevation " + fmt(f.elevation) + "°";
    $("v-frameinfo").textContent = info;
    fillSide(c, f);
    for (var d = 1; d <= 2; d++) {                 // the next frames, ahead of the scrub
      var nf = fs[(cur.frame + d) % fs.length];
      if (nf.src) { var pre = new Image(); pre.src = nf.src; }
    }
    var h = "#item=" + cur.cell + "&frame=" + cur.frame;
    if (location.hash !== h) history.replaceState(null, "", h);
  }

  function fillSide(c, f) {
    side.textContent = "";
    var m = data.meshes[c.mesh] || {};
    var cfg = c.config !== undefined ? data.configs[c.config] : null;
    side.appendChild(el("h3", null, "Frame"));
    if (f.error) side.appendChild(el("div", "errbox", f.error));
    (f.warnings || []).forEach(function (w) { side.appendChild(el("div", "warnbox", w)); });
    var links = el("div", "links");
    link(links, f.src, "image");
    link(links, f.svg, "SVG");
    link(links, f.json, "sidecar JSON");
    side.appendChild(links);
    var dl = el("dl");
    [["file", f.name], ["status", f.status], ["azimuth", f.azimuth], ["elevation", f.elevation],
     ["seconds", seconds(f.seconds)]].forEach(function (p) {
      if (p[1] === undefined || p[1] === null) return;
      dl.appendChild(el("dt", null, p[0])); dl.appendChild(el("dd", null, typeof p[1] === "string" ? p[1] : fmt(p[1])));
    });
    side.appendChild(dl);
    section("Item", { mesh: m.path || m.label, job: data.rows.length && c.job ? c.job : undefined, style: c.style,
      "style (renderer)": cfg && cfg.style !== c.style ? cfg.style : undefined, frames: c.frames.length,
      failed: frames(c).filter(function (x) { return !x.src; }).length || undefined,
      "seconds (all frames)": seconds(total(frames(c))) });
    if (c.warnings && c.warnings.length) c.warnings.forEach(function (w) { side.appendChild(el("div", "warnbox", w)); });
    if (cfg && cfg.params) section("Parameters", cfg.params);
    if (c.camera !== undefined) section("Camera", data.cameras[c.camera]);
    if (cfg && cfg.camera) section("Camera settings", cfg.camera);
    if (cfg && cfg.light) section("Light", cfg.light);
    if (cfg && cfg.render) section("Render", cfg.render);
    if (cfg && cfg.outline) section("Outline", cfg.outline.enabled ? cfg.outline : { enabled: false });
    section("Mesh", { name: m.name, format: m.format, faces: m.faces, vertices: m.vertices, objects: m.objects,
      materials: m.materials, "has UVs": m.has_uv, sha256: m.sha256 });
    section("Renderer", { GL: c.gl || data.gl || undefined, npr: c.npr || data.npr || undefined });
    if (!cfg) side.appendChild(el("p", "help", "No sidecar was found for this item's frames."));
  }

  function openViewer(ci, fi) {
    if (!data.cells[ci]) return;
    stop();
    cur.cell = ci;
    cur.frame = Math.max(0, Math.min(data.cells[ci].frames.length - 1, fi || 0));
    var c = data.cells[ci], m = data.meshes[c.mesh] || {};
    $("v-title").textContent = (c.job && data.rows.some(function (r) { return r.job !== c.job; }) ? c.job + " · " : "") +
      (m.label || "") + " · " + c.style;
    if (!dlg.open) dlg.showModal();
    showFrame();
  }
  function step(d) {
    var n = data.cells[cur.cell].frames.length;
    cur.frame = (cur.frame + d + n) % n;
    showFrame();
  }
  function visibleCells() {
    return Array.prototype.filter.call(document.querySelectorAll("button.cell"), function (b) {
      return b.offsetParent !== null;
    }).map(function (b) { return +b.dataset.c; });
  }
  function stepItem(d) {
    var list = visibleCells();
    if (!list.length) return;
    var i = list.indexOf(cur.cell);
    var next = list[i < 0 ? 0 : (i + d + list.length) % list.length];
    openViewer(next, cur.frame);
  }
  function stop() {
    if (cur.playing) { clearInterval(cur.playing); cur.playing = null; }
    $("v-play").textContent = "▶ play";
  }
  function togglePlay() {
    if (cur.playing) { stop(); return; }
    if (data.cells[cur.cell].frames.length < 2) return;
    cur.playing = setInterval(function () { step(1); }, 125);
    $("v-play").textContent = "❚❚ pause";
  }
  $("v-prev").addEventListener("click", function () { stop(); step(-1); });
  $("v-next").addEventListener("click", function () { stop(); step(1); });
  $("v-play").addEventListener("click", togglePlay);
  $("v-prev-item").addEventListener("click", function () { stepItem(-1); });
  $("v-next-item").addEventListener("click", function () { stepItem(1); });
  $("v-close").addEventListener("click", function () { dlg.close(); });
  slider.addEventListener("input", function () { stop(); cur.frame = +slider.value; showFrame(); });
  Array.prototype.forEach.call(document.querySelectorAll("#v-mode .btn"), function (b) {
    b.addEventListener("click", function () { cur.mode = b.dataset.mode; showFrame(); });
  });
  dlg.addEventListener("close", function () {
    stop();
    cur.cell = -1;
    if (location.hash) history.replaceState(null, "", location.pathname + location.search);
  });
  dlg.addEventListener("keydown", function (ev) {
    if (ev.target === slider && (ev.key === "ArrowLeft" || ev.key === "ArrowRight")) { ev.preventDefault(); }
    if (ev.key === "ArrowLeft") { stop(); step(-1); ev.preventDefault(); }
    else if (ev.key === "ArrowRight") { stop(); step(1); ev.preventDefault(); }
    else if (ev.key === "ArrowUp") { stepItem(-1); ev.preventDefault(); }
    else if (ev.key === "ArrowDown") { stepItem(1); ev.preventDefault(); }
    else if (ev.key === " ") { togglePlay(); ev.preventDefault(); }
  });
  dlg.addEventListener("click", function (ev) { if (ev.target === dlg) dlg.close(); });

  // a link to one item: #item=ID&frame=K
  var mh = /^#item=(\d+)(?:&frame=(\d+))?$/.exec(location.hash);
  if (mh) openViewer(+mh[1], +(mh[2] || 0));
  window.nprGallery = { open: openViewer, filter: applyFilter, data: data,
    loadAll: function () { Array.prototype.forEach.call(thumbs, loadThumb); } };
})();
