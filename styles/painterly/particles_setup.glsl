// Coherent painterly strokes, step 1 of 2 (transform feedback): one surface particle
// (Meier 1996) in, at most one stroke out.  The particle is projected with this
// frame's camera and kept where it faces the viewer, is not hidden (the frame's depth)
// and lies on the reference's object; its colour is the reference blurred at
// sigma = f_sigma R at that point (a normalised convolution: premultiplied mip levels
// divided by their coverage), its stroke is traced both ways from it along the normal
// of the blurred luminance gradient (Hertzmann 1998's rule, with the curvature filter
// and a limit on the turn per step), ending where the reference departs from its
// colour, leaves the object or crosses onto another surface.  Finer layers keep only
// the particles where the reference at their scale differs from the coarser layer's
// by more than the threshold (faded over +-25 %, so strokes come and go smoothly).
// Pixels: canvas (output) pixels, x right, y up; the G-buffer is u_gscale times finer.
#include "common.glsl"

#define MAX_HALF 8          // steps each way from the particle: 17 control points at most

#if defined VERTEX_SHADER
in vec3 in_pos;
in vec3 in_nrm;
in float in_layer;
in float in_rand;

uniform sampler2D u_ref;           // the reference, premultiplied, with mip levels
uniform sampler2D gbuffer_normal;  // this frame: view normal, w = linear depth (0 = background)
uniform vec2 u_size;               // canvas size, pixels
uniform float u_gscale;            // G-buffer pixels per canvas pixel
uniform float u_radius[4];         // brush radius per layer, canvas pixels
uniform float u_lod[4];            // colour blur per layer: mip level of u_ref
uniform float u_ref_px;            // canvas pixels per reference texel
uniform float u_threshold;         // T, 0..255 colour distance
uniform float u_stop;              // a stroke ends where the reference departs by more (0..255)
uniform float u_fc;                // curvature filter
uniform float u_max_turn;          // most turn per step, radians
uniform float u_flat;              // flat areas: steer by the gradient this many times coarser
uniform float u_eps;               // gradient magnitude (per reference texel) that counts as none
uniform int u_min_half;            // steps each way before the colour may end a stroke
uniform int u_max_half;            // steps each way at most
uniform float u_opacity;
uniform vec3 u_jitter_hsv;
uniform vec3 u_jitter_rgb;
uniform float u_cos_edge;          // strokes stay on faces turned less than this from theirs
uniform int u_skip_flat;           // drop largest-brush strokes the underpainting already shows

out vec4 v_p0; out vec4 v_p1; out vec4 v_p2; out vec4 v_p3; out vec4 v_p4;
out vec4 v_p5; out vec4 v_p6; out vec4 v_p7; out vec4 v_p8;
out vec4 v_color;   // rgb, a = opacity (times the layer fade)
out vec4 v_misc;    // radius, control points, centre x, centre y
out vec4 v_geo;     // linear depth, its slope in x and y per pixel, depth tolerance
out vec4 v_nrm;     // view normal, keep (> 0.5)

vec3 ref_at(vec2 px, float lod) {
    vec4 c = textureLod(u_ref, px / u_size, lod);
    return c.a > 1e-3 ? c.rgb / c.a : vec3(0.0);
}
float cover_at(vec2 px, float lod) { return textureLod(u_ref, px / u_size, lod).a; }

float lum_at(vec2 px, float lod) {
    vec4 c = textureLod(u_ref, px / u_size, lod);
    return c.a > 1e-3 ? luminance(c.rgb / c.a) : 0.0;
}

// luminance gradient at a mip level, per reference texel of that level
vec2 gradient_at(vec2 px, float lod) {
    float h = exp2(lod) * u_ref_px;
    return vec2(lum_at(px + vec2(h, 0.0), lod) - lum_at(px - vec2(h, 0.0), lod),
                lum_at(px + vec2(0.0, h), lod) - lum_at(px - vec2(0.0, h), lod)) * 0.5;
}

// the stroke direction at a point: the normal of the luminance gradient at the
// layer's blur, or `u_flat` times coarser where that vanishes, else `fallback`
vec2 field_dir(vec2 px, float lod, vec2 fallback) {
    vec2 gr = gradient_at(px, lod);
    float m = length(gr);
    if (m <= u_eps && u_flat > 1.0) { gr = gradient_at(px, lod + log2(u_flat)); m = length(gr); }
    return m > u_eps ? vec2(-gr.y, gr.x) / m : fallback;
}

// the particle's own random numbers (integer hash: the same on every GPU)
float h1(float x, float k) { return hash12(uvec2(floatBitsToUint(x), uint(k)), 40503u); }

vec3 rgb2hsv(vec3 c) {
    float mx = max(c.r, max(c.g, c.b)), mn = min(c.r, min(c.g, c.b)), d = mx - mn;
    float h = 0.0;
    if (d > 0.0) {
        if (mx == c.r) h = mod((c.g - c.b) / d, 6.0);
        else if (mx == c.g) h = (c.b - c.r) / d + 2.0;
        else h = (c.r - c.g) / d + 4.0;
        h /= 6.0;
    }
    return vec3(h, mx > 0.0 ? d / mx : 0.0, mx);
}
vec3 hsv2rgb(vec3 c) {
    vec3 k = mod(vec3(5.0, 3.0, 1.0) + 6.0 * c.x, 6.0);
    return c.z - c.z * c.y * clamp(min(k, 4.0 - k), 0.0, 1.0);
}

void main() {
    v_nrm = vec4(0.0);
    v_p0 = v_p1 = v_p2 = v_p3 = v_p4 = v_p5 = v_p6 = v_p7 = v_p8 = vec4(0.0);
    v_color = vec4(0.0); v_misc = vec4(0.0); v_geo = vec4(0.0);
    int layer = int(in_layer + 0.5);
    mat4 mv = u_view * u_model;
    vec4 pv = mv * vec4(in_pos, 1.0);
    vec3 nv = normalize(mat3(mv) * in_nrm);
    vec3 to_eye = u_ortho > 0.5 ? vec3(0.0, 0.0, 1.0) : normalize(-pv.xyz);
    float facing = dot(nv, to_eye);
    if (facing < 0.05) return;
    vec4 clip = u_proj * pv;
    vec2 c = (clip.xy / clip.w * 0.5 + 0.5) * u_size;
    if (any(lessThan(c, vec2(0.0))) || any(greaterThanEqual(c, u_size))) return;
    float depth = -pv.z;
    vec4 g = texelFetch(gbuffer_normal, ivec2(c * u_gscale), 0);
    // model units per canvas pixel at this depth
    float unit = u_ortho > 0.5 ? 2.0 / (u_proj[1][1] * u_size.y) : 2.0 * depth / (u_proj[1][1] * u_size.y);
    float nz = max(abs(nv.z), 0.25);
    float tol = 2.5 * unit / nz + 0.004 * depth;
    if (g.w <= 0.0 || depth > g.w + tol) return;          // hidden, or off the object
    float R = u_radius[layer];
    float lod = u_lod[layer];
    if (cover_at(c, 0.0) < 0.5) return;
    vec3 col = ref_at(c, lod);
    float fade = 1.0;
    if (layer > 0) {
        float e = 3.0 * 255.0 * length(col - ref_at(c, u_lod[layer - 1]));
        fade = smoothstep(0.75 * u_threshold, 1.25 * u_threshold, e);
        if (fade < 0.02) return;
    }
    // colour jitter (the paper's j_h, j_s, j_v, j_r, j_g, j_b), fixed per particle
    if (any(greaterThan(u_jitter_hsv, vec3(0.0)))) {
        vec3 hsv = rgb2hsv(col);
        hsv.x = fract(hsv.x + (h1(in_rand, 1.0) - 0.5) * u_jitter_hsv.x);
        hsv.y = clamp(hsv.y + (h1(in_rand, 2.0) - 0.5) * u_jitter_hsv.y, 0.0, 1.0);
        hsv.z = clamp(hsv.z + (h1(in_rand, 3.0) - 0.5) * u_jitter_hsv.z, 0.0, 1.0);
        col = hsv2rgb(hsv);
    }
    col = clamp(col + (vec3(h1(in_rand, 4.0), h1(in_rand, 5.0), h1(in_rand, 6.0)) - 0.5) * u_jitter_rgb, 0.0, 1.0);

    // depth of the particle's tangent plane at a pixel offset (for the clip tests)
    vec2 slope = nv.xy / nz * unit;
    float dtol = max(3.0 * R * unit, 0.03) + tol;

    // the stroke: both ways from the particle along the gradient's normal
    vec2 pts[2 * MAX_HALF + 1];
    int nb = 0, nf = 0;
    vec2 back[MAX_HALF];
    vec2 fwd[MAX_HALF];
    // where the reference is flat at both scales: up and to the right at 37 degrees,
    // as the planner does (a fixed direction keeps each stroke's turn coherent)
    vec2 fallback = vec2(0.8, 0.6);
    float cos_turn = cos(u_max_turn);
    vec2 d0 = field_dir(c, lod, fallback);
    // how far the underpainting (the reference at the largest brush's blur) departs
    // from the stroke's colour along it: under one 8-bit step, the stroke adds nothing
    float departs = 255.0 * length(ref_at(c, u_lod[0]) - col);
    for (int side = 0; side < 2; ++side) {
        vec2 p = c;
        vec2 prev = side == 0 ? d0 : -d0;
        int n = 0;
        for (int k = 0; k < MAX_HALF; ++k) {
            if (k >= u_max_half) break;
            vec2 d = prev;
            if (k > 0) {
                d = field_dir(p, lod, prev);
                if (dot(d, prev) < 0.0) d = -d;
                d = u_fc * d + (1.0 - u_fc) * prev;
                d = length(d) > 1e-6 ? normalize(d) : prev;
                if (dot(d, prev) < cos_turn) {      // turn at most max_turn per step
                    float a = u_max_turn * (prev.x * d.y - prev.y * d.x < 0.0 ? -1.0 : 1.0);
                    d = vec2(prev.x * cos(a) - prev.y * sin(a), prev.x * sin(a) + prev.y * cos(a));
                }
            }
            vec2 q = p + R * d;
            if (any(lessThan(q, vec2(0.0))) || any(greaterThanEqual(q, u_size))) break;
            if (cover_at(q, 0.0) < 0.5) break;
            vec4 gq = texelFetch(gbuffer_normal, ivec2(q * u_gscale), 0);
            if (gq.w <= 0.0 || abs(gq.w - (depth + dot(slope, q - c))) > dtol) break;
            if (dot(gq.xyz, nv) < u_cos_edge) break;
            vec3 rq = ref_at(q, lod);
            if (k >= u_min_half && 255.0 * length(rq - col) > u_stop) break;
            departs = max(departs, 255.0 * length((layer == 0 ? rq : ref_at(q, u_lod[0])) - col));
            if (side == 0) fwd[k] = q; else back[k] = q;
            n = k + 1;
            prev = d;
            p = q;
        }
        if (side == 0) nf = n; else nb = n;
    }
    if (u_skip_flat == 1 && layer == 0 && departs < 1.0) return;
    int count = nb + nf + 1;
    for (int i = 0; i < 2 * MAX_HALF + 1; ++i) pts[i] = c;
    for (int i = 0; i < MAX_HALF; ++i) if (i < nb) pts[nb - 1 - i] = back[i];
    pts[nb] = c;
    for (int i = 0; i < MAX_HALF; ++i) if (i < nf) pts[nb + 1 + i] = fwd[i];
    // pad with the last point
    for (int i = 0; i < 2 * MAX_HALF + 1; ++i) if (i >= count) pts[i] = pts[count - 1];
    v_p0 = vec4(pts[0], pts[1]);   v_p1 = vec4(pts[2], pts[3]);   v_p2 = vec4(pts[4], pts[5]);
    v_p3 = vec4(pts[6], pts[7]);   v_p4 = vec4(pts[8], pts[9]);   v_p5 = vec4(pts[10], pts[11]);
    v_p6 = vec4(pts[12], pts[13]); v_p7 = vec4(pts[14], pts[15]); v_p8 = vec4(pts[16], pts[16]);
    v_color = vec4(col, u_opacity * fade);
    v_misc = vec4(R, float(count), c);
    v_geo = vec4(depth, slope, dtol);
    v_nrm = vec4(nv, 1.0);
}
#endif

#if defined GEOMETRY_SHADER
layout(points) in;
layout(points, max_vertices = 1) out;
in vec4 v_p0[]; in vec4 v_p1[]; in vec4 v_p2[]; in vec4 v_p3[]; in vec4 v_p4[];
in vec4 v_p5[]; in vec4 v_p6[]; in vec4 v_p7[]; in vec4 v_p8[];
in vec4 v_color[]; in vec4 v_misc[]; in vec4 v_geo[]; in vec4 v_nrm[];
out vec4 s_p0; out vec4 s_p1; out vec4 s_p2; out vec4 s_p3; out vec4 s_p4;
out vec4 s_p5; out vec4 s_p6; out vec4 s_p7; out vec4 s_p8;
out vec4 s_color; out vec4 s_misc; out vec4 s_geo; out vec4 s_nrm;
void main() {
    if (v_nrm[0].w < 0.5) return;       // no stroke from this particle in this frame
    s_p0 = v_p0[0]; s_p1 = v_p1[0]; s_p2 = v_p2[0]; s_p3 = v_p3[0]; s_p4 = v_p4[0];
    s_p5 = v_p5[0]; s_p6 = v_p6[0]; s_p7 = v_p7[0]; s_p8 = v_p8[0];
    s_color = v_color[0]; s_misc = v_misc[0]; s_geo = v_geo[0]; s_nrm = v_nrm[0];
    gl_Position = vec4(0.0);
    EmitVertex();
    EndPrimitive();
}
#endif

#if defined FRAGMENT_SHADER
out vec4 o_color;
void main() { o_color = vec4(0.0); }    // never runs: the rasteriser is off during capture
#endif
