// The painting, to the pass's output (supersampled, straight alpha): the strokes'
// canvas (output size, premultiplied, over nothing) composited over the underpainting
// -- on the object the reference blurred at the largest brush's scale over the pixel's
// own part of the surface (part_ref.glsl; mixed with the paper by `underpaint`), so a
// gap between strokes shows a colour of the painting and of that part -- or the paper; and the paint relief lit (Hertzmann 2002, "Fast paint texture"): the
// strokes' composited height field gives a normal by central differences, lit from the
// upper left as a canvas on a wall -- brighter where the paint faces the light, darker
// where it turns away, a little gloss on the ridges.  `u_relief` is the slope per unit
// height and pixel (0: flat paint).
// Drawn at the canvas size; with supersampling (UPSAMPLE) a second draw copies the
// painting to the output's u_factor x u_factor blocks.
#include "common.glsl"
#if defined FRAGMENT_SHADER && defined UPSAMPLE
uniform sampler2D u_painted;
uniform int u_factor;
out vec4 o_color;
void main() { o_color = fetch(u_painted, pixel() / u_factor); }
#elif defined FRAGMENT_SHADER
uniform sampler2D canvas;
uniform sampler2D u_height;       // height x coverage (premultiplied, over 0)
uniform sampler2D u_clip;         // canvas size: view normal, depth
uniform sampler2D u_ref;          // premultiplied reference with mips
#if !ONE_ID
uniform sampler2D u_ids;          // canvas size: object, material
#endif
uniform float u_cos_edge;         // creases: where the normal turns by more
uniform float u_ppu;              // canvas pixels per model unit at depth 1 (ortho: anywhere)
uniform float u_lod;              // the underpainting's blur
uniform float u_underpaint;       // 0..1; < 0: no underpainting (paper under the strokes)
uniform vec4 u_paper;             // rgb, a = 0 on a transparent background
uniform float u_relief;
uniform float u_gloss;
out vec4 o_color;
float height(ivec2 p) { return fetch(u_height, p).r; }
float ppu_at(float depth) { return u_ortho > 0.5 ? u_ppu : u_ppu / max(depth, 1e-3); }
#define PR_SIZE size
#define PR_COS_EDGE u_cos_edge
#define PR_PPU(d) ppu_at(d)
#define PR_MIP_BLUR 1
vec2 size;
#include "part_ref.glsl"
void main() {
    ivec2 p = pixel();
    size = vec2(textureSize(canvas, 0));
    vec4 c = fetch(canvas, p);
    vec4 base = vec4(u_paper.rgb * u_paper.a, u_paper.a);
    vec4 g = fetch(u_clip, p);
    if (u_underpaint >= 0.0 && c.a < 0.999 && g.w > 0.0) {
#if !ONE_ID
        vec2 ids = fetch(u_ids, p).xy;
#else
        vec2 ids = vec2(1.0);
#endif
        vec4 r;
        if (c.a > 0.9) {        // the strokes all but cover it: the plain blur will do
            r = textureLod(u_ref, (vec2(p) + 0.5) / size, u_lod);
            r = r.a > 1e-3 ? vec4(r.rgb / r.a, 1.0) : vec4(0.0);
        } else {
            r = part_ref(vec2(p) + 0.5, u_lod, normalize(g.xyz), g.w, ids);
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
