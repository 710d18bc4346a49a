// The painting, to the pass's output (supersampled, straight alpha): the strokes'
// canvas (output size, premultiplied, over nothing) composited over the underpainting
// -- on the object the reference blurred at the largest brush's scale over the pixel's
// own part of the surface (part_ref.glsl; mixed with the paper by `underpaint`), so a
// gap between strokes shows a colour of the painting and of that part -- or the paper; and the paint relief lit (Hertzmann 2002, "Fast paint texture"): the
// strokes' composited height field gives a normal by central differences, lit from the
// upper left as a canvas on a wall -- brighter where the paint faces the light, darker
// where it turns away, a little gloss on the ridges.  `u_relief` is the slope per unit
// height and pixel (0: flat paint).
// The underpainting is gathered at half the canvas size first (UNDERPAINT).
// Drawn at the canvas size; with supersampling (UPSAMPLE) a second draw copies the
// painting to the output's u_factor x u_factor blocks.
#include "common.glsl"
#if defined FRAGMENT_SHADER && defined UPSAMPLE
uniform sampler2D u_painted;
uniform int u_factor;
out vec4 o_color;
void main() { o_color = fetch(u_painted, pixel() / u_factor); }
#elif defined FRAGMENT_SHADER
// Both programs below gather the reference over the pixel's part (part_ref.glsl).
uniform sampler2D canvas;
uniform sampler2D u_clip;         // canvas size: view normal, depth
uniform sampler2D u_ref;          // premultiplied reference with mips
#if !ONE_ID
uniform sampler2D u_ids;          // canvas size: object, material
#endif
uniform float u_cos_edge;         // creases: where the normal turns by more
uniform float u_ppu;              // canvas pixels per model unit at depth 1 (ortho: anywhere)
uniform float u_lod;              // the underpainting's blur
uniform float u_ref_bias;
out vec4 o_color;
float ppu_at(float depth) { return u_ortho > 0.5 ? u_ppu : u_ppu / max(depth, 1e-3); }
#define PR_SIZE size
#define PR_COS_EDGE u_cos_edge
#define PR_PPU(d) ppu_at(d)
#define PR_MIP_BLUR 1
#define PR_REF_BIAS u_ref_bias
vec2 size;
#include "part_ref.glsl"
#if defined UNDERPAINT
// The underpainting at half the canvas size per axis (UNDERPAINT): the reference blurred
// over its own part (part_ref.glsl) at the first pixel of each 2 x 2 block, where a
// pixel of the block shows through the strokes; a = 0 where none does or there is no
// surface; a = 0.5 where the block straddles a seam.  The blur is at the largest brush's scale (sigma >= 6 pixels), so a sample
// per block loses nothing; the final pass takes it only where the block's first pixel
// is on its own part and gathers the part itself beside a seam.
void main() {
    size = vec2(textureSize(canvas, 0));
    ivec2 p = pixel() * 2;
    ivec2 hi = ivec2(size) - 1;
    float a = min(min(fetch(canvas, p).a, fetch(canvas, min(p + ivec2(1, 0), hi)).a),
                  min(fetch(canvas, min(p + ivec2(0, 1), hi)).a, fetch(canvas, min(p + ivec2(1, 1), hi)).a));
    vec4 g = fetch(u_clip, p);
    o_color = vec4(0.0);
    // nothing to gather: left as cleared (0).  A discard, not a return: llvmpipe runs
    // every branch, but skips the rest for a block whose fragments are all discarded
    if (a >= 0.9 || g.w <= 0.0) discard;
#if !ONE_ID
    vec2 ids = fetch(u_ids, p).xy;
#else
    vec2 ids = vec2(1.0);
#endif
    vec3 n0 = normalize(g.xyz);
    vec4 r = part_ref(vec2(p) + 0.5, u_lod, n0, g.w, ids);
    if (r.a <= 0.0) return;
    // a = 1: every pixel of the block on the surface is on this sample's part (the
    // final pass takes it as it is); 0.5: the block straddles a seam or a silhouette
    float ppu = ppu_at(g.w);
    bool whole = true;
    for (int k = 1; k < 4; ++k) {
        ivec2 q = min(p + ivec2(k & 1, k >> 1), hi);
        if (fetch(u_clip, q).w > 0.0 && !pr_same(vec2(p) + 0.5, vec2(q - p), n0, g.w, ids, ppu)) whole = false;
    }
    o_color = vec4(r.rgb, whole ? 1.0 : 0.5);
}
#else
uniform sampler2D u_height;       // height x coverage (premultiplied, over 0)
uniform float u_underpaint;       // 0..1; < 0: no underpainting (paper under the strokes)
uniform vec4 u_paper;             // rgb, a = 0 on a transparent background
uniform float u_relief;
uniform float u_gloss;
uniform sampler2D u_under;        // the underpainting at half size (UNDERPAINT above)
float height(ivec2 p) { return fetch(u_height, p).r; }
void main() {
    ivec2 p = pixel();
    size = vec2(textureSize(canvas, 0));
    vec4 c = fetch(canvas, p);
    vec4 base = vec4(u_paper.rgb * u_paper.a, u_paper.a);
    vec4 g = fetch(u_clip, p);
    // no paint and no underpainting: the paper, as the target is cleared (a discard:
    // llvmpipe skips the rest for blocks all of paper -- most of the background)
    if (c.a <= 0.0 && (u_underpaint < 0.0 || g.w <= 0.0)) discard;
    if (u_underpaint >= 0.0 && c.a < 0.999 && g.w > 0.0) {
#if !ONE_ID
        vec2 ids = fetch(u_ids, p).xy;
#else
        vec2 ids = vec2(1.0);
#endif
        // where the strokes all but cover it the plain blur will do; else the half-size
        // underpainting at the nearest sample (a block's first pixel) on this pixel's own
        // part: its block's, or beside a seam a neighbouring block's; the plain blur
        // where none is (a part under two pixels wide)
        vec4 r = vec4(-1.0);
        if (c.a <= 0.9) {
            ivec2 b = p / 2;
            vec4 u0 = fetch(u_under, b);
            if (u0.a > 0.75) r = vec4(u0.rgb, 1.0);          // a block all on one part
            vec3 n0 = normalize(g.xyz);
            float ppu = ppu_at(g.w);
            ivec2 top = ivec2(textureSize(u_under, 0)) - 1;
            for (int k = 0; k < 9 && r.a < 0.0; ++k) {
                ivec2 cb = clamp(b + ivec2(k % 3 == 1 ? -1 : (k % 3 == 2 ? 1 : 0),
                                           k / 3 == 1 ? -1 : (k / 3 == 2 ? 1 : 0)), ivec2(0), top);
                vec4 u = fetch(u_under, cb);
                ivec2 src = cb * 2;
                if (u.a > 0.5 && (src == p || pr_same(vec2(p) + 0.5, vec2(src - p), n0, g.w, ids, ppu))) {
                    r = vec4(u.rgb, 1.0);
                    break;
                }
            }
        }
        if (r.a < 0.0) {        // (one sample for both: llvmpipe samples every branch)
            r = textureLod(u_ref, (vec2(p) + 0.5) / size, max(u_lod - u_ref_bias, 0.0));
            r = r.a > 1e-3 ? vec4(r.rgb / r.a, 1.0) : vec4(0.0);
        }
        if (r.a > 0.0) base = vec4(mix(u_paper.rgb, r.rgb, u_underpaint), 1.0);
    }
    vec4 pm = c + (1.0 - c.a) * base;
    if (pm.a <= 0.0) { o_color = vec4(0.0); return; }
    vec3 rgb = pm.rgb / pm.a;
    if (u_relief > 0.0 && c.a > 0.0) {
        float gx = height(p + ivec2(1, 0)) - height(p - ivec2(1, 0));
        float gy = height(p + ivec2(0, 1)) - height(p - ivec2(0, 1));
        vec3 n = normalize(vec3(-gx * u_relief, -gy * u_relief, 1.0));
        const vec3 l = vec3(-0.48, 0.56, 0.67);       // unit: from the upper left
        float diffuse = dot(n, l) / l.z;              // 1 where the paint is flat
        float shade = clamp(1.0 + 0.9 * (diffuse - 1.0), 0.55, 1.35);
        vec3 hv = normalize(l + vec3(0.0, 0.0, 1.0));
        float gloss = pow(max(dot(n, hv), 0.0), 40.0) - pow(hv.z, 40.0);
        rgb = rgb * shade + u_gloss * max(gloss, 0.0);
    }
    o_color = vec4(clamp(rgb, 0.0, 1.0), pm.a);
}
#endif
#endif
