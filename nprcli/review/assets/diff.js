// npr diff page: filter frames by name, failing only; hold a button to see the old frame in place of the new.
(function () {
  "use strict";
  var $ = function (id) { return document.getElementById(id); };
  var arts = Array.prototype.slice.call(document.querySelectorAll("article.frame"));
  var nameInput = $("f-name"), failingBox = $("f-failing"), count = $("count");
  function apply() {
    var words = (nameInput.value || "").trim().toLowerCase().split(/\s+/).filter(Boolean);
    var shown = 0;
    arts.forEach(function (a) {
      var show = words.every(function (w) { return a.dataset.name.indexOf(w) >= 0; }) &&
        (!failingBox.checked || a.dataset.failing === "1");
      a.hidden = !show;
      if (show) shown += 1;
    });
    Array.prototype.forEach.call(document.querySelectorAll("section.block"), function (s) {
      var list = s.querySelectorAll("article.frame");
      if (!list.length) return;
      s.hidden = !Array.prototype.some.call(list, function (a) { return !a.hidden; });
    });
    count.textContent = shown + " of " + arts.length + " frames shown";
    $("none-shown").hidden = shown > 0 || !arts.length;
  }
  if (nameInput) {
    var t = null;
    nameInput.addEventListener("input", function () { clearTimeout(t); t = setTimeout(apply, 60); });
    failingBox.addEventListener("change", apply);
  }
  Array.prototype.forEach.call(document.querySelectorAll("button.flip"), function (b) {
    var img = b.closest("figure").querySelector("img");
    if (!img) return;
    var newSrc = img.getAttribute("src"), oldSrc = img.dataset.old;
    var show = function (old) { img.setAttribute("src", old ? oldSrc : newSrc); b.setAttribute("aria-pressed", old ? "true" : "false"); };
    b.addEventListener("pointerdown", function () { show(true); });
    ["pointerup", "pointerleave", "blur"].forEach(function (e) { b.addEventListener(e, function () { show(false); }); });
    b.addEventListener("keydown", function (ev) { if (ev.key === " " || ev.key === "Enter") { ev.preventDefault(); show(true); } });
    b.addEventListener("keyup", function () { show(false); });
  });
  window.nprDiff = { filter: apply };
})();
