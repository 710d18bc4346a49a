// Painterly strokes, drawn: every stroke record is one instance, a ribbon along the
// uniform cubic B-spline of its control points (end points tripled), in paint order.
// Both painters draw with this program: the anchored painter's records come from the
// setup pass (particles_setup.glsl), the planner's from the CPU.
//
// The brush (docs/painterly.md, "Brushwork"): the stroke starts round where the brush
// touches down and ends in a taper where it lifts (a dab, one control point, is a round
// dot); its edge wanders a little; bristle
// streaks run along it (value streaks in the paint, and gaps where a bristle carried
// little), and towards the end the paint runs out and the stroke breaks into its
// streaks (dry brush).  Each stroke also writes its paint's height (Hertzmann 2002,
// "Fast paint texture"): composited like its colour into the height target, lit
// afterwards (relief.glsl).
//
// Paint respects the drawing: a fragment paints only where this frame's surface is the
// stroke's own -- the same object and material as under its anchor, near the tangent
// plane of the centre line beside it, on a face turned less than `edge_angle` from the
// centre line's -- so strokes stay inside silhouettes, occluding contours, parts and
// creases.  Per-instance depth with a GREATER test: a stroke blends at most once per
// pixel.  Output premultiplied (the canvas is).  Painted at the output size: the
// strokes carry their own antialiasing.
#include "common.glsl"

#define SAMPLES 2            // ribbon samples per spline segment
#define TIP 1.3              // the tapered tip reaches this many radii past the last point

#if defined VERTEX_SHADER
in vec4 s_p0; in vec4 s_p1; in vec4 s_p2; in vec4 s_p3; in vec4 s_p4;
in vec4 s_p5; in vec4 s_p6; in vec4 s_p7; in vec4 s_p8;
in vec4 s_color; in vec4 s_misc;
uniform vec2 u_size;
uniform float u_count;        // instances in this draw
uniform sampler2D u_clip;     // view normal, depth (canvas size)
#if !ONE_ID
uniform sampler2D u_ids;
#endif
out vec2 v_off;               // across (pixels from the centre line), along (pixels from the start)
out vec4 v_surf;              // the centre line beside the fragment: view normal, depth
out vec2 v_centre;            // ... its position
flat out vec4 v_color;
flat out vec4 v_misc;         // radius, length (pixels), random, the anchor's distance along (pixels)
flat out vec2 v_ids;

vec2 P[17];
int N;
vec2 cp(int k) { return P[clamp(k - 2, 0, N - 1)]; }
float ci(int k) { return float(clamp(k - 2, 0, N - 1)); }

void main() {
    P[0] = s_p0.xy;  P[1] = s_p0.zw;  P[2] = s_p1.xy;  P[3] = s_p1.zw;  P[4] = s_p2.xy;
    P[5] = s_p2.zw;  P[6] = s_p3.xy;  P[7] = s_p3.zw;  P[8] = s_p4.xy;  P[9] = s_p4.zw;
    P[10] = s_p5.xy; P[11] = s_p5.zw; P[12] = s_p6.xy; P[13] = s_p6.zw; P[14] = s_p7.xy;
    P[15] = s_p7.zw; P[16] = s_p8.xy;
    vec2 anchor = s_p8.zw;
    float R = s_misc.x;
    N = int(s_misc.y + 0.5);
    float L = N >= 2 ? max(s_misc.w, 0.0) : 0.0;
    // the particle's control point: the brush texture is laid from it both ways, so it
    // stays on the surface as the stroke's two halves change length with the view
    int ia = 0;
    for (int i = 0; i < 17; ++i) {
        if (i < N && all(equal(P[i], anchor))) { ia = i; break; }
    }
    float a0 = N >= 2 ? float(ia) / float(N - 1) * L : 0.0;
    float half_w = R + 1.0;                         // incl. the antialiasing fringe
    int j = gl_VertexID / 2 - 1;                    // -1: start cap, then samples, then the tip
    float side = (gl_VertexID & 1) == 0 ? 1.0 : -1.0;
    int nsamp = N >= 2 ? (N + 1) * SAMPLES + 1 : 1;
    vec2 pos, tang;
    float along = 0.0;
    int jj = clamp(j, 0, nsamp - 1);
    if (N >= 2) {
        float u = float(jj) / float(SAMPLES);       // spline parameter, segments 0 .. N
        int seg = min(int(floor(u)), N);
        float t = u - float(seg);
        vec2 q0 = cp(seg), q1 = cp(seg + 1), q2 = cp(seg + 2), q3 = cp(seg + 3);
        float t2 = t * t, t3 = t2 * t;
        vec4 w = vec4((1.0 - t) * (1.0 - t) * (1.0 - t), 3.0 * t3 - 6.0 * t2 + 4.0,
                      -3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0, t3) / 6.0;
        pos = w.x * q0 + w.y * q1 + w.z * q2 + w.w * q3;
        // arc length: the same weights over the control points' indices (steps of
        // about equal length), scaled to the stroke's length
        float idx = w.x * ci(seg) + w.y * ci(seg + 1) + w.z * ci(seg + 2) + w.w * ci(seg + 3);
        along = idx / float(N - 1) * L;
        tang = (-(1.0 - t) * (1.0 - t) * q0 + (3.0 * t2 - 4.0 * t) * q1 + (-3.0 * t2 + 2.0 * t + 1.0) * q2
                + t2 * q3) * 0.5;
        if (length(tang) < 1e-6) tang = P[N - 1] - P[0];
    } else {
        pos = P[0];
        // a dab: along the direction the random number gives (fixed per stroke)
        float a = s_misc.z * 6.2831853;
        tang = vec2(cos(a), sin(a));
    }
    tang = length(tang) > 1e-6 ? normalize(tang) : vec2(1.0, 0.0);
    vec2 nrm = vec2(-tang.y, tang.x);
    vec2 centre = pos;
    if (j < 0) {                                    // the round start, before the first point
        pos -= tang * half_w;
        along = -half_w;
    } else if (j >= nsamp) {                        // the tip, past the last point
        float tip = N >= 2 ? TIP * R + 1.0 : half_w;    // a dab is a round dot
        pos += tang * tip;
        along = L + tip;
    }
    // the surface under the centre line (at the end points for the caps)
    v_surf = texelFetch(u_clip, clamp(ivec2(centre), ivec2(0), ivec2(u_size) - 1), 0);
    v_centre = centre;
    pos += nrm * side * half_w;
    v_off = vec2(side * half_w, along);
    v_color = s_color;
    v_misc = vec4(R, L, s_misc.z, a0);
#if !ONE_ID
    v_ids = texelFetch(u_ids, clamp(ivec2(anchor), ivec2(0), ivec2(u_size) - 1), 0).xy;
#else
    v_ids = vec2(1.0);
#endif
    vec2 ndc = pos / u_size * 2.0 - 1.0;
    gl_Position = vec4(ndc, (float(gl_InstanceID) + 1.0) / (u_count + 1.0) * 2.0 - 1.0, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
uniform sampler2D u_clip;
#if !ONE_ID
uniform sampler2D u_ids;
#endif
uniform sampler2D u_brush;      // R paint, G height, B dryness, A edge (nprcli/painterly/brush.py)
uniform sampler2D u_ref;        // premultiplied reference with mips (its coverage, for bleeding)
uniform float u_cos_edge;
uniform float u_bleed;          // canvas pixels a stroke may cover beyond the object
uniform vec2 u_size;
uniform float u_ppu;            // canvas pixels per model unit at depth 1 (ortho: anywhere)
uniform float u_bristles;       // strength of the bristle streaks
uniform float u_dry;            // how soon the paint runs out along a stroke
uniform float u_clip_on;        // 0: paint anywhere (tests, the bare brush)
uniform float u_ref_bias;       // u_ref's mip levels coarser than the canvas
in vec2 v_off;
in vec4 v_surf;
in vec2 v_centre;
flat in vec4 v_color;
flat in vec4 v_misc;
flat in vec2 v_ids;
layout(location = 0) out vec4 o_color;
layout(location = 1) out vec4 o_height;

void main() {
    float R = v_misc.x, L = v_misc.y, rnd = v_misc.z;
    float a = v_off.y;
    float lat = v_off.x;
    // the brush's width along the stroke: round where it touches down, tapering to a
    // point where it lifts (over the last radius and the tip beyond it)
    // (a dab, L = 0, is a round dot: the brush set down and lifted in place)
    bool dab = L <= 0.0;
    float w = 1.0;
    if (a < 0.0 || dab) w = sqrt(max(1.0 - (a * a) / (0.85 * 0.85 * R * R), 0.0));
    float t = dab ? 0.0 : clamp((a - (L - 0.3 * R)) / ((TIP + 0.3) * R), 0.0, 1.0);
    w *= pow(1.0 - t, 0.75);
    float across = clamp(0.5 + 0.5 * lat / max(w * R, 0.5), 0.0, 1.0);     // bristles converge in the tip
    vec2 tuv = vec2((a - v_misc.w) / (7.0 * R) + rnd * 13.0, across);
    vec4 b = texture(u_brush, tuv);
    w *= 1.0 + 0.16 * u_bristles * (b.a - 0.5);        // the edge wanders (b.a: the nearer edge's noise)
    float cov = clamp(w * R - abs(lat) + 0.5, 0.0, 1.0);
    if (cov <= 0.0) discard;
    // paint runs out along the stroke: the drier clumps of bristles leave nothing
    float load = dab ? 1.0 : 1.0 - u_dry * smoothstep(0.2 * L, L + TIP * R, a);
    float keep = smoothstep(b.b - 0.12, b.b + 0.12, load + 0.1);
    float streaks = clamp(u_bristles, 0.0, 1.0);
    cov *= mix(1.0, smoothstep(0.0, 0.3, b.r), 0.4 * streaks) * mix(1.0, keep, streaks);
    cov *= v_color.a;
    if (cov <= 0.002) discard;
    if (u_clip_on > 0.5) {
        vec4 g = texelFetch(u_clip, ivec2(gl_FragCoord.xy), 0);
        if (g.w <= 0.0) {
            if (u_bleed <= 0.0) discard;
            float near = textureLod(u_ref, gl_FragCoord.xy / u_size, max(log2(u_bleed) - u_ref_bias, 0.0)).a;
            if (near <= 0.01) discard;
        } else {
#if !ONE_ID
            if (any(greaterThan(abs(texelFetch(u_ids, ivec2(gl_FragCoord.xy), 0).xy - v_ids), vec2(0.5)))) discard;
#endif
            if (v_surf.w > 0.0) {
                vec3 n = normalize(v_surf.xyz);
                float ppu = u_ortho > 0.5 ? u_ppu : u_ppu / max(v_surf.w, 1e-3);
                float expect = v_surf.w + dot(n.xy, gl_FragCoord.xy - v_centre) / (max(n.z, 0.2) * ppu);
                if (abs(g.w - expect) > (0.6 * R + 3.0) / ppu + 0.004 * v_surf.w) discard;
                if (dot(g.xyz, n) < u_cos_edge) discard;
            }
        }
    }
    // value streaks along the clumps of bristles
    vec3 col = clamp(v_color.rgb * (1.0 + 0.24 * streaks * (b.r - 0.5)), 0.0, 1.0);
    o_color = vec4(col * cov, cov);
    // the paint's height: a flat-topped body thinning at its edges and where the paint
    // runs out, the bristles' ridges on it
    float s = abs(lat) / max(w * R, 0.5);
    float body = 1.0 - 0.6 * smoothstep(0.3, 1.0, s);
    float h = body * (0.55 + 0.45 * load) * (1.0 - 0.3 * t) * (1.0 + 0.35 * streaks * (b.g - 0.5));
    o_height = vec4(h * cov, 0.0, 0.0, cov);
}
#endif
