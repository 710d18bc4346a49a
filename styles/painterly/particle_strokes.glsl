// Coherent painterly strokes, step 2 of 2: every stroke the setup step kept is one
// instance, a ribbon along the uniform cubic B-spline of its control points (end
// points tripled) with round caps, drawn in paint order.  A fragment paints only
// where this frame's surface is the stroke's own: on the object (unless `bleed`),
// near the depth of the stroke's tangent plane and on a face turned less than the
// edge angle from it, so strokes stay inside silhouettes, occluding contours and
// creases.  Per-instance depth with a GREATER test: a stroke blends at most once
// per pixel.  Output premultiplied (the canvas is premultiplied).  Painted at the
// output size: the strokes carry their own antialiasing.
#include "common.glsl"

#define SAMPLES 2            // ribbon samples per spline segment

#if defined VERTEX_SHADER
in vec4 s_p0; in vec4 s_p1; in vec4 s_p2; in vec4 s_p3; in vec4 s_p4;
in vec4 s_p5; in vec4 s_p6; in vec4 s_p7; in vec4 s_p8;
in vec4 s_color; in vec4 s_misc; in vec4 s_geo; in vec4 s_nrm;
uniform vec2 u_size;
uniform float u_count;        // instances in this draw
out vec2 v_off;
flat out float v_radius;
flat out vec4 v_color;
flat out vec4 v_geo;
flat out vec3 v_nrm;
flat out vec2 v_centre;

vec2 P[17];
int N;
vec2 cp(int k) { return P[clamp(k - 2, 0, N - 1)]; }

void main() {
    P[0] = s_p0.xy;  P[1] = s_p0.zw;  P[2] = s_p1.xy;  P[3] = s_p1.zw;  P[4] = s_p2.xy;
    P[5] = s_p2.zw;  P[6] = s_p3.xy;  P[7] = s_p3.zw;  P[8] = s_p4.xy;  P[9] = s_p4.zw;
    P[10] = s_p5.xy; P[11] = s_p5.zw; P[12] = s_p6.xy; P[13] = s_p6.zw; P[14] = s_p7.xy;
    P[15] = s_p7.zw; P[16] = s_p8.xy;
    float R = s_misc.x;
    N = int(s_misc.y + 0.5);
    float half_w = R + 1.0;                         // incl. the antialiasing fringe
    int j = gl_VertexID / 2 - 1;                    // -1: start cap, then samples, then end cap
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
        pos = ((1.0 - t) * (1.0 - t) * (1.0 - t) * q0 + (3.0 * t3 - 6.0 * t2 + 4.0) * q1
               + (-3.0 * t3 + 3.0 * t2 + 3.0 * t + 1.0) * q2 + t3 * q3) / 6.0;
        tang = (-(1.0 - t) * (1.0 - t) * q0 + (3.0 * t2 - 4.0 * t) * q1 + (-3.0 * t2 + 2.0 * t + 1.0) * q2
                + t2 * q3) * 0.5;
        if (length(tang) < 1e-6) tang = P[N - 1] - P[0];
    } else {
        pos = P[0];
        tang = vec2(1.0, 0.0);
    }
    tang = length(tang) > 1e-6 ? normalize(tang) : vec2(1.0, 0.0);
    vec2 nrm = vec2(-tang.y, tang.x);
    if (j < 0 || j >= nsamp) {                      // a round cap beyond the end
        float dir = j < 0 ? -1.0 : 1.0;
        pos += dir * tang * half_w;
        along = half_w;
    }
    pos += nrm * side * half_w;
    v_off = vec2(side * half_w, along);
    v_radius = R;
    v_color = s_color;
    v_geo = s_geo;
    v_nrm = s_nrm.xyz;
    v_centre = s_misc.zw;
    vec2 ndc = pos / u_size * 2.0 - 1.0;
    gl_Position = vec4(ndc, (float(gl_InstanceID) + 1.0) / (u_count + 1.0) * 2.0 - 1.0, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;
uniform float u_cos_edge;
uniform float u_bleed;          // canvas pixels a stroke may cover beyond the object
uniform sampler2D u_ref;        // premultiplied reference with mips (its coverage, for bleeding)
uniform vec2 u_size;
uniform float u_gscale;         // G-buffer pixels per canvas pixel
in vec2 v_off;
flat in float v_radius;
flat in vec4 v_color;
flat in vec4 v_geo;
flat in vec3 v_nrm;
flat in vec2 v_centre;
out vec4 o_color;
void main() {
    float cov = clamp(v_radius + 0.5 - length(v_off), 0.0, 1.0) * v_color.a;
    if (cov <= 0.0) discard;
    vec4 g = texelFetch(gbuffer_normal, ivec2(gl_FragCoord.xy * u_gscale), 0);
    if (g.w <= 0.0) {
        if (u_bleed <= 0.0) discard;
        float near = textureLod(u_ref, gl_FragCoord.xy / u_size, max(log2(u_bleed), 0.0)).a;
        if (near <= 0.01) discard;
    } else {
        float expect = v_geo.x + dot(v_geo.yz, gl_FragCoord.xy - v_centre);
        if (abs(g.w - expect) > v_geo.w || dot(g.xyz, v_nrm) < u_cos_edge) discard;
    }
    o_color = vec4(v_color.rgb * cov, cov);
}
#endif
