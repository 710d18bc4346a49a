#!/usr/bin/env bash
# npr-review.sh BASE: render the meshes changed since the commit BASE, as they were at BASE
# and as they are now, into review/ (a gallery page of each and an `npr diff` report), and
# exit 1 when one renders differently beyond the threshold (or fails to render).
#
#   NPR_STYLES         styles to render (default toon,lines)
#   NPR_FRAMES         turntable frames per mesh and style (default 8)
#   NPR_SIZE           frame size (default 256x256)
#   NPR_THRESHOLD      fraction of a frame's pixels that may change (default 0.1%)
#   NPR_REVIEW_DIR     where the pages go (default review)
#   NPR_ALLOW_CHANGES  1: report a changed rendering, but do not fail on it
set -euo pipefail
base="${1:?usage: npr-review.sh BASE_COMMIT}"
styles="${NPR_STYLES:-toon,lines}"
frames="${NPR_FRAMES:-8}"
size="${NPR_SIZE:-256x256}"
threshold="${NPR_THRESHOLD:-0.1%}"
out="$(pwd)/${NPR_REVIEW_DIR:-review}"
render=(--styles "$styles" --frames "$frames" --size "$size" --html --quiet)

rm -rf "$out"
mkdir -p "$out"
# The meshes added, changed or renamed since BASE (a deleted one has nothing to render).
mapfile -d '' changed < <(git diff -z --name-only --diff-filter=d "$base"...HEAD -- \
    ':(icase)*.obj' ':(icase)*.stl' ':(icase)*.ply' ':(icase)*.off' ':(icase)*.glb' ':(icase)*.gltf')
if [ ${#changed[@]} -eq 0 ]; then
    echo "npr-review: no mesh changed since $base"
    exit 0
fi
echo "npr-review: ${#changed[@]} mesh(es) changed since $base"

status=0
# Now: one page of every changed mesh in every style (exit 1 when a frame failed to render).
npr gallery "${changed[@]}" "${render[@]}" -o "$out/new" || status=1

# Then: the same paths in a checkout of BASE, those that existed there.
tree="$(mktemp -d)"
trap 'git worktree remove --force "$tree/base" >/dev/null 2>&1 || true; rm -rf "$tree"' EXIT
git worktree add --quiet --detach "$tree/base" "$base"
old=()
for m in "${changed[@]}"; do
    if git cat-file -e "$base:$m" 2>/dev/null; then old+=("$m"); fi
done
if [ ${#old[@]} -eq 0 ]; then
    echo "npr-review: every changed mesh is new; nothing to compare (see $out/new/index.html)"
    exit "$status"
fi
(cd "$tree/base" && npr gallery "${old[@]}" "${render[@]}" -o "$out/old") || true

# Frame by frame: exit 1 when a frame changed beyond the threshold, is missing or failed.
diff_rc=0
npr diff "$out/old/batch-report.json" "$out/new/batch-report.json" \
    --threshold "$threshold" -o "$out/diff" || diff_rc=$?
if [ "$diff_rc" -eq 1 ] && [ "${NPR_ALLOW_CHANGES:-}" = 1 ]; then
    echo "npr-review: renderings changed (allowed: NPR_ALLOW_CHANGES=1); see $out/diff/index.html"
    diff_rc=0
fi
[ "$diff_rc" -eq 0 ] || status=$diff_rc
exit "$status"
