// Anchored painterly strokes, step 1 of 2 (transform feedback): one surface particle
// (Meier 1996) in, at most one stroke out.
//
// The particle is projected with this frame's camera and kept where it faces the viewer
// and is not hidden.  Its stroke has a length fixed per particle (min_length ..
// max_length steps, split between the two sides of the particle) and is grown from it
// both ways, each step a fixed length *on the surface* (so the stroke keeps its length
// and shape from frame to frame; foreshortening shortens it on screen as it would a
// mark on the surface), along the field: with `direction = "surface"` the isophotes of
// a light fixed on the model (curves on the surface, the same in every view), with
// planar sections about the model's up axis where that light's shading is flat; with
// "image" the normal of the reference's luminance gradient (Hertzmann 1998, re-traced
// each frame).  The curvature filter and a limit on the turn per step apply.  A stroke
// ends early only at the drawing's boundaries, which are fixed on the surface: another
// object or material, a crease (the normal turns by more than `edge_angle`), a depth
// step, the silhouette, a change of the material's colour by more than `edge_stop` --
// and, past half of min_length on its side, where the reference departs from the
// stroke's colour by more than `edge_stop` (Hertzmann's rule), at the point where it
// does, so the end moves smoothly as the shading slides over the surface.
// Colour: the reference blurred at sigma = f_sigma R under the particle over its own
// part of the surface (part_ref.glsl), plus the style's jitter (fixed per particle).
// Strokes fade in and out rather than pop: a finer layer's where the reference at its
// scale departs from the coarser one's by about `threshold` (T/2 .. 3T/2), every stroke as
// its surface turns away (a threshold on the facing ratio fixed per particle, which
// also keeps the density on screen even: a surface seen at a slant shows as many
// particles per pixel as one seen square on).
// Pixels: canvas pixels, x right, y up.
#include "common.glsl"

#define MAX_STEPS 16        // control points: MAX_STEPS + 1

#if defined VERTEX_SHADER
in vec3 in_pos;
in vec3 in_nrm;
in float in_layer;
in float in_rand;
in vec3 in_gx;                     // surface gradients of the normal's x, y, z (model units)
in vec3 in_gy;
in vec3 in_gz;

uniform sampler2D u_ref;           // the reference, premultiplied, with mip levels
uniform sampler2D u_field;         // (n . l_f, albedo luminance, albedo r - b, 1) x coverage, mips
uniform sampler2D u_clip;          // view normal, w = linear depth (0 = background)
#if !ONE_ID
uniform sampler2D u_ids;           // object id, material id
#endif
uniform vec2 u_size;               // canvas size, pixels
uniform float u_radius[4];         // brush radius per layer, canvas pixels
uniform float u_lod[4];            // colour blur per layer: mip level
uniform float u_threshold;         // T, 0..255 colour distance
uniform float u_stop;              // material colour change that ends a stroke (0..255)
uniform float u_fc;                // curvature filter
uniform float u_max_turn;          // most turn per step, radians
uniform int u_min_steps;           // stroke length range, steps
uniform int u_max_steps;
uniform float u_opacity;
uniform vec3 u_jitter_hsv;
uniform vec3 u_jitter_rgb;
uniform float u_divide;            // divisionism: each stroke one of a few pure hues, its value kept
uniform float u_cos_edge;          // a stroke stops where the normal turns by more
uniform int u_direction;           // 0: surface field, 1: image gradient
uniform vec3 u_up_view;            // the model's up axis (view space): planar sections
uniform vec3 u_side_view;          // a second axis, for faces square to the first
uniform float u_ppu;               // canvas pixels per model unit at depth 1 (ortho: anywhere)
uniform float u_ppu_ref;           // ... at the model's centre: R pixels there = one step
uniform float u_ref_bias;          // u_ref, u_field: mip levels coarser than the canvas (1: half size)
uniform vec3 u_light_model;        // the field's light, model space (fixed on the model)
uniform vec3 u_up_model;           // the model's up axis, model space
uniform vec3 u_side_model;         // the second axis, model space

out vec4 v_p0; out vec4 v_p1; out vec4 v_p2; out vec4 v_p3; out vec4 v_p4;
out vec4 v_p5; out vec4 v_p6; out vec4 v_p7; out vec4 v_p8;
out vec4 v_color;   // rgb, a = opacity (times the fades)
out vec4 v_misc;    // radius, control points, random, length in pixels
out float v_keep;

vec4 ref4(vec2 px, float lod) { return textureLod(u_ref, px / u_size, max(lod - u_ref_bias, 0.0)); }
vec3 ref_at(vec2 px, float lod) {
    vec4 c = ref4(px, lod);
    return c.a > 1e-3 ? c.rgb / c.a : vec3(0.0);
}
vec4 field_at(vec2 px, float lod) {
    vec4 f = textureLod(u_field, px / u_size, max(lod - u_ref_bias, 0.0));
    return f.w > 1e-3 ? f / f.w : vec4(0.0);
}
float scalar_at(vec2 px, float lod) {
    if (u_direction == 0) return field_at(px, lod).x;
    vec4 c = ref4(px, lod);
    return c.a > 1e-3 ? luminance(c.rgb / c.a) : 0.0;
}
// the gradient at the blur of mip level `lod`: a Sobel stencil h = 2^lod pixels wide
// over samples two levels finer.  A mip level's texels are 2^lod pixels: sampled at that
// level alone the blur shifts with the object's position on the texel grid, and the
// direction of a long stroke with it, from frame to frame; the stencil of finer samples
// is a blur that moves with the image.
vec2 gradient_at(vec2 px, float lod) {
    float h = exp2(lod);
    float l = max(lod - 2.0, 0.0);
    float s[9];
    for (int j = 0; j < 3; ++j)
        for (int i = 0; i < 3; ++i)
            s[j * 3 + i] = scalar_at(px + vec2(float(i - 1), float(j - 1)) * h, l);
    float gx = (s[2] - s[0]) + 2.0 * (s[5] - s[3]) + (s[8] - s[6]);
    float gy = (s[6] - s[0]) + 2.0 * (s[7] - s[1]) + (s[8] - s[2]);
    return vec2(gx, gy) / (8.0 * h);
}
// planar sections: the surface's intersection with planes square to the up axis
vec2 section_dir(vec3 n) {
    vec3 t = cross(n, u_up_view);
    if (dot(t, t) < 0.04) t = cross(n, u_side_view);
    return length(t.xy) > 1e-4 ? normalize(t.xy) : vec2(0.8, 0.6);
}
// the stroke direction at a point: along the level sets of the field (its gradient
// turned by 90 degrees, so the orientation is the same in every frame), leaning to the
// sections where the field changes by less than about SECTIONS over one radius.  The
// sections are fixed on the surface; the level sets, traced in the image, drift a
// little from frame to frame where the field is nearly flat, and a long stroke's end
// with them (bunny at 2048^2, frames 3 degrees apart: band-pass correlation 0.52 with
// 0.03, 0.57 with 0.1, 0.71 with the sections alone, which band the form)
#define SECTIONS 0.1
vec2 field_dir(vec2 px, float lod, float R, vec3 n) {
    vec2 g = gradient_at(px, lod) * R;
    vec2 d = vec2(-g.y, g.x) + SECTIONS * section_dir(n);
    return length(d) > 1e-6 ? normalize(d) : vec2(0.8, 0.6);
}
// direction = "surface": the stroke's direction is fixed on the surface per particle --
// along the isophote of the model-fixed light through it (from the normal's gradients,
// smoothed on the mesh over about one step of the first layer), leaning to the planar
// section where the shading changes little over a step -- and carried along the stroke
// in the tangent plane of each point it reaches (the fixed direction less its normal
// part), so the stroke is a curve on the surface that no view changes: no gradient is
// taken in the image, whose blur would move with the view.
vec3 particle_dir(vec3 n, float step_model) {
    vec3 g = (u_light_model.x * in_gx + u_light_model.y * in_gy + u_light_model.z * in_gz) * step_model;
    vec3 t = cross(n, g);
    vec3 sec = cross(n, u_up_model);
    if (dot(sec, sec) < 0.04) sec = cross(n, u_side_model);
    sec = length(sec) > 1e-6 ? normalize(sec) : vec3(0.0);
    vec3 d = t + SECTIONS * sec;
    if (length(d) < 1e-6) d = length(sec) > 1e-6 ? sec : vec3(1.0, 0.0, 0.0);
    return normalize(d);
}
// the on-screen direction of view-space tangent t at the canvas point px, depth `depth`
vec2 screen_dir(vec3 t, vec2 px, float depth) {
    vec2 d = t.xy;
    if (u_ortho < 0.5) {
        vec2 ndc = px / u_size * 2.0 - 1.0;
        vec2 xy_over_depth = vec2((ndc.x + u_proj[2][0]) / u_proj[0][0], (ndc.y + u_proj[2][1]) / u_proj[1][1]);
        d += xy_over_depth * t.z;
    }
    return length(d) > 1e-6 ? normalize(d) : vec2(0.0);
}
vec2 carried_dir(vec3 tv, vec3 n, vec2 px, float depth, vec2 fallback) {
    vec3 t = tv - dot(tv, n) * n;
    vec2 d = screen_dir(t, px, depth);
    return dot(d, d) > 0.5 ? d : fallback;
}
float ppu_at(float depth) { return u_ortho > 0.5 ? u_ppu : u_ppu / max(depth, 1e-3); }
#define PR_SIZE u_size
#define PR_COS_EDGE u_cos_edge
#define PR_PPU(d) ppu_at(d)
#define PR_REF_BIAS u_ref_bias
#include "part_ref.glsl"
bool same_ids(vec2 a, vec2 b) { return all(lessThan(abs(a - b), vec2(0.5))); }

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
    v_keep = 0.0;
    v_p0 = v_p1 = v_p2 = v_p3 = v_p4 = v_p5 = v_p6 = v_p7 = v_p8 = vec4(0.0);
    v_color = vec4(0.0); v_misc = vec4(0.0);
    int layer = int(in_layer + 0.5);
    mat4 mv = u_view * u_model;
    vec4 pv = mv * vec4(in_pos, 1.0);
    vec3 nv = normalize(mat3(mv) * in_nrm);
    vec3 to_eye = u_ortho > 0.5 ? vec3(0.0, 0.0, 1.0) : normalize(-pv.xyz);
    float facing = dot(nv, to_eye);
    // fades out as its surface turns away, at a slant of its own
    float fade = smoothstep(0.5 * h1(in_rand, 7.0), 0.5 * h1(in_rand, 7.0) + 0.2, facing);
    if (fade < 0.02) return;
    vec4 clip = u_proj * pv;
    vec2 c = (clip.xy / clip.w * 0.5 + 0.5) * u_size;
    if (any(lessThan(c, vec2(0.0))) || any(greaterThanEqual(c, u_size))) return;
    float depth = -pv.z;
    vec4 g = texelFetch(u_clip, ivec2(c), 0);
    float unit = 1.0 / ppu_at(depth);                  // model units per canvas pixel
    float nz = max(abs(nv.z), 0.25);
    float tol = 2.5 * unit / nz + 0.004 * depth;
    if (g.w <= 0.0 || depth > g.w + tol) return;      // hidden, or off the object
#if !ONE_ID
    vec2 ids = texelFetch(u_ids, ivec2(c), 0).xy;
#else
    vec2 ids = vec2(1.0);
#endif
    float R = u_radius[layer];
    float lod = u_lod[layer];
    vec3 n0 = normalize(g.xyz);
    // the colour of the particle's own part, blurred at the layer's scale
    vec3 col = part_ref(c, lod, n0, g.w, ids).rgb;
    vec3 base = col;
    if (layer > 0) {
        float e = 3.0 * 255.0 * length(col - part_ref(c, u_lod[layer - 1], n0, g.w, ids).rgb);
        fade *= smoothstep(0.5 * u_threshold, 1.5 * u_threshold, e);
        if (fade < 0.02) return;
    }
    // divisionism (Seurat, Signac; `divide`): each stroke takes a hue of its own from
    // a small palette round the reference's -- its own hue (about half the strokes),
    // the neighbours 30 degrees either side, the complement (a third of them on a grey,
    // whose mixture so stays grey; fewer on a saturated colour) -- at a raised
    // saturation and with the reference's luminance, so the dots are distinct colours
    // that mix in the eye to the reference's: the form and its edges read from the
    // values, the light's warmth and the shadow's coolness from the mixture
    if (u_divide > 0.0) {
        vec3 hsv = rgb2hsv(col);
        float lum = luminance(col);
        float pick = h1(in_rand, 11.0);
        float comp = mix(0.32, 0.18, clamp(hsv.y / 0.3, 0.0, 1.0));   // a grey's mixture stays grey
        float off = pick < comp ? 0.5 : (pick < comp + 0.15 ? 1.0 / 12.0 : (pick < comp + 0.3 ? -1.0 / 12.0 : 0.0));
        float sat = max(hsv.y, 0.36);
        vec3 pure = hsv2rgb(vec3(fract(hsv.x + off), sat, 1.0));
        pure *= lum / max(luminance(pure), 1e-3);
        float over = max(max(pure.r, pure.g), pure.b);
        if (over > 1.0) {                   // too light for its hue: towards white, luminance kept
            vec3 top = pure / over;
            pure = mix(top, vec3(1.0), clamp((lum - luminance(top)) / max(1.0 - luminance(top), 1e-3), 0.0, 1.0));
        }
        col = mix(col, clamp(pure, 0.0, 1.0), u_divide);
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

    // the stroke's length, fixed per particle, and how it splits about the particle
    int total = u_min_steps + int(floor(h1(in_rand, 8.0) * float(u_max_steps - u_min_steps + 1)));
    total = clamp(total, 0, MAX_STEPS);
    int nfwd_max = int(floor(float(total) * (0.3 + 0.4 * h1(in_rand, 9.0)) + 0.5));
    int nback_max = total - nfwd_max;
    vec4 fa = field_at(c, max(lod - 2.0, 0.0));        // the material colour under the particle
    float cos_turn = cos(u_max_turn);
    float step_ref = R / u_ppu_ref;                     // one step, model units on the surface
    vec3 tv = normalize(mat3(mv) * particle_dir(normalize(in_nrm), step_ref));
    vec2 d0 = u_direction == 0 ? carried_dir(tv, n0, c, g.w, vec2(0.8, 0.6)) : field_dir(c, lod, R, n0);
    vec2 fwd[MAX_STEPS];
    vec2 back[MAX_STEPS];
    int nf = 0, nb = 0;
    float len_px = 0.0;
    for (int side = 0; side < 2; ++side) {
        int nmax = side == 0 ? nfwd_max : nback_max;
        vec2 p = c;
        vec3 np = n0;
        float dp = g.w;
        float ep = 0.0;                 // the reference's departure from the stroke's colour at p
        vec2 prev = side == 0 ? d0 : -d0;
        int n = 0;
        for (int k = 0; k < MAX_STEPS; ++k) {
            if (k >= nmax) break;
            vec2 d = prev;
            if (k > 0) {
                d = u_direction == 0 ? carried_dir(tv, np, p, dp, prev) : field_dir(p, lod, R, np);
                if (dot(d, prev) < 0.0) d = -d;
                d = u_fc * d + (1.0 - u_fc) * prev;
                d = length(d) > 1e-6 ? normalize(d) : prev;
                if (dot(d, prev) < cos_turn) {      // turn at most max_turn per step
                    float a = u_max_turn * (prev.x * d.y - prev.y * d.x < 0.0 ? -1.0 : 1.0);
                    d = vec2(prev.x * cos(a) - prev.y * sin(a), prev.x * sin(a) + prev.y * cos(a));
                }
            }
            // a step of fixed length on the surface: shorter on screen where it slants away
            float nzp = max(np.z, 0.2);
            float slope = dot(np.xy, d) / nzp;
            float ppu = ppu_at(dp);
            float stp = step_ref * ppu / sqrt(1.0 + slope * slope);
            vec2 q = p + stp * d;
            if (any(lessThan(q, vec2(0.0))) || any(greaterThanEqual(q, u_size))) break;
            vec4 gq = texelFetch(u_clip, ivec2(q), 0);
            if (gq.w <= 0.0) break;                                   // the silhouette
            float expect = dp + slope * stp / ppu;
            if (abs(gq.w - expect) > 0.5 * stp / ppu + 3.0 / ppu + 0.004 * dp) break;   // a depth step
            if (dot(gq.xyz, np) < u_cos_edge) break;                   // a crease
#if !ONE_ID
            if (!same_ids(texelFetch(u_ids, ivec2(q), 0).xy, ids)) break;   // another part
#endif
            vec4 fq = field_at(q, max(lod - 2.0, 0.0));
            if (255.0 * length(vec2(fq.y - fa.y, 0.5 * (fq.z - fa.z))) > u_stop) break;   // a colour edge
            // past min_length the stroke ends where the reference departs from its colour
            // by more than edge_stop (Hertzmann's rule): at the very point it does, so the
            // end moves smoothly as the shading moves over the surface
            float eq = 255.0 * length(ref_at(q, lod) - base);
            float f = 1.0;
            if (k >= min(1, u_min_steps) && eq > u_stop) f = clamp((u_stop - ep) / max(eq - ep, 1e-3), 0.0, 1.0);
            if (f < 0.999) {
                if (f > 0.05) {
                    q = p + f * stp * d;
                    if (side == 0) fwd[k] = q; else back[k] = q;
                    len_px += f * stp;
                    n = k + 1;
                }
                break;
            }
            if (side == 0) fwd[k] = q; else back[k] = q;
            len_px += stp;
            n = k + 1;
            prev = d;
            p = q;
            ep = eq;
            np = normalize(gq.xyz);
            dp = gq.w;
        }
        if (side == 0) nf = n; else nb = n;
    }
    int count = nb + nf + 1;
    vec2 pts[MAX_STEPS + 1];
    for (int i = 0; i < MAX_STEPS + 1; ++i) pts[i] = c;
    for (int i = 0; i < MAX_STEPS; ++i) if (i < nb) pts[nb - 1 - i] = back[i];
    for (int i = 0; i < MAX_STEPS; ++i) if (i < nf && nb + 1 + i <= MAX_STEPS) pts[nb + 1 + i] = fwd[i];
    for (int i = 0; i < MAX_STEPS + 1; ++i) if (i >= count) pts[i] = pts[count - 1];
    v_p0 = vec4(pts[0], pts[1]);   v_p1 = vec4(pts[2], pts[3]);   v_p2 = vec4(pts[4], pts[5]);
    v_p3 = vec4(pts[6], pts[7]);   v_p4 = vec4(pts[8], pts[9]);   v_p5 = vec4(pts[10], pts[11]);
    v_p6 = vec4(pts[12], pts[13]); v_p7 = vec4(pts[14], pts[15]); v_p8 = vec4(pts[16], c);
    v_color = vec4(col, u_opacity * fade);
    v_misc = vec4(R, float(count), h1(in_rand, 10.0), len_px);
    v_keep = 1.0;
}
#endif

#if defined GEOMETRY_SHADER
layout(points) in;
layout(points, max_vertices = 1) out;
in vec4 v_p0[]; in vec4 v_p1[]; in vec4 v_p2[]; in vec4 v_p3[]; in vec4 v_p4[];
in vec4 v_p5[]; in vec4 v_p6[]; in vec4 v_p7[]; in vec4 v_p8[];
in vec4 v_color[]; in vec4 v_misc[]; in float v_keep[];
out vec4 s_p0; out vec4 s_p1; out vec4 s_p2; out vec4 s_p3; out vec4 s_p4;
out vec4 s_p5; out vec4 s_p6; out vec4 s_p7; out vec4 s_p8;
out vec4 s_color; out vec4 s_misc;
void main() {
    if (v_keep[0] < 0.5) return;       // no stroke from this particle in this frame
    s_p0 = v_p0[0]; s_p1 = v_p1[0]; s_p2 = v_p2[0]; s_p3 = v_p3[0]; s_p4 = v_p4[0];
    s_p5 = v_p5[0]; s_p6 = v_p6[0]; s_p7 = v_p7[0]; s_p8 = v_p8[0];
    s_color = v_color[0]; s_misc = v_misc[0];
    gl_Position = vec4(0.0);
    EmitVertex();
    EndPrimitive();
}
#endif

#if defined FRAGMENT_SHADER
out vec4 o_color;
void main() { o_color = vec4(0.0); }    // never runs: the rasteriser is off during capture
#endif
