// The `lines` pass kind (nprcli/passes/lines.py): stroke segments drawn as
// screen-space capsules, one instance per segment (nprcli/lines/strokes.py gives
// window-pixel end points, their depths and widths).
//
// The capsules: the vertex stage expands a 4-vertex strip around the segment by
// half the larger width plus one pixel; the fragment stage measures the distance
// from the pixel to the segment and compares it with the width interpolated along
// it (round caps, so strokes join without gaps), antialiased.  Visibility is decided per point of the segment's centre line, not
// per fragment of the widened quad: every fragment takes the centre-line point
// closest to it, interpolates that point's depth and compares it with the depth
// buffer at that point, so a line is never clipped by the very surface it lies
// on, and its whole cross-section shares one verdict.  Output is premultiplied,
// blended with MAX so overlapping capsules at joints do not darken.
//
// Two programs in this file, chosen by a define:
//   (none)           the capsules
//   LINES_COMPOSITE  full screen: the premultiplied line layer over the
//                    straight-alpha image under it
// LINES_MASKS = n (1..4: up to the 14 line types, four an attachment; --layers): the
// capsules also write n mask attachments, channel k of mask j the coverage of line
// type u_mask_types[j][k], whatever its colour -- the frame's lines and their masks
// in one draw.
#include "common.glsl"

#if defined LINES_COMPOSITE
#include "fullscreen_vs.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D u_under;   // straight alpha
uniform sampler2D u_layer;   // premultiplied
out vec4 o_color;
void main() {
    ivec2 p = pixel();
    vec4 s = fetch(u_under, p);
    vec4 l = fetch(u_layer, p);
    float a = l.a + s.a * (1.0 - l.a);
    vec3 premul = l.rgb + s.rgb * s.a * (1.0 - l.a);
    o_color = a > 0.0 ? vec4(premul / a, a) : vec4(0.0);
}
#endif

#else  // the capsules

// MAX_LINE_TYPES and the LINE_<NAME> codes are defined from nprcli/lines/types.py
uniform vec4 u_color[MAX_LINE_TYPES];    // straight RGBA per line type

#if defined VERTEX_SHADER
in vec2 in_a;             // stroke segment end points, window pixels of the internal size
in vec2 in_b;
in vec2 in_z;             // linear view depth of the ends
in vec2 in_w;             // full width at the ends, internal pixels
in vec2 in_s;             // distance along the stroke at the ends (dashes), internal pixels
in float in_type;
in float in_strength;     // alpha factor of this segment (suggestive contours fade)
flat out float v_strength;
flat out vec2 v_a;
flat out vec2 v_b;
flat out vec2 v_depth;
flat out vec2 v_half;     // half widths at the ends
flat out vec2 v_s;
flat out int v_type;

void main() {
    v_type = int(in_type + 0.5);
    v_strength = in_strength;
    v_a = in_a;
    v_b = in_b;
    v_depth = in_z;
    v_half = 0.5 * in_w;
    v_s = in_s;
    float ext = max(v_half.x, v_half.y) + 1.0;
    vec2 d = in_b - in_a;
    float len = length(d);
    vec2 t = len > 1e-6 ? d / len : vec2(1.0, 0.0);
    vec2 n = vec2(-t.y, t.x);
    int corner = gl_VertexID;
    vec2 p = ((corner & 1) == 0 ? in_a - t * ext : in_b + t * ext) + n * ((corner & 2) == 0 ? -ext : ext);
    gl_Position = vec4(p / u_resolution * 2.0 - 1.0, 0.0, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
flat in vec2 v_a;
flat in vec2 v_b;
flat in vec2 v_depth;
flat in vec2 v_half;
flat in vec2 v_s;
flat in int v_type;
flat in float v_strength;

uniform sampler2D u_zbuffer;     // the geometry pass's depth attachment (window depth)
uniform int u_hidden;            // 0 off, 1 faint, 2 dashed
uniform float u_hidden_alpha;
uniform float u_hidden_width;    // factor on the width of hidden lines
uniform float u_dash;            // dash period, internal pixels
uniform float u_depth_bias;      // relative depth tolerance
uniform int u_hidden_layers;     // hidden lines behind at most this many front-facing surfaces (0 = any)
uniform sampler2D u_peel;        // linear depth of the second front-facing layer (peel.glsl; 0 = none)
#if defined LINES_MASKS
uniform ivec4 u_mask_types[LINES_MASKS];   // the line type of each mask channel (-1: none)
layout(location = 0) out vec4 o_color;
layout(location = 1) out vec4 o_mask0;
#if LINES_MASKS > 1
layout(location = 2) out vec4 o_mask1;
#endif
#if LINES_MASKS > 2
layout(location = 3) out vec4 o_mask2;
#endif
#if LINES_MASKS > 3
layout(location = 4) out vec4 o_mask3;
#endif
#else
out vec4 o_color;
#endif

// The farthest second-layer depth of the 3x3 pixels around q (none counts as
// infinitely far): a hidden point behind it has two front-facing surfaces in front.
float second_layer(ivec2 q) {
    ivec2 size = textureSize(u_peel, 0);
    float zmax = 0.0;
    for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i) {
            float z = texelFetch(u_peel, clamp(q + ivec2(i, j), ivec2(0), size - 1), 0).x;
            zmax = max(zmax, z <= 0.0 ? 1e30 : z);
        }
    return zmax;
}

// Window depth (0..1) -> linear view depth, from the projection matrix.
float linear_depth(float w) {
    float ndc = 2.0 * w - 1.0;
    float A = u_proj[2][2], B = u_proj[3][2];
    return u_ortho > 0.5 ? (B - ndc) / A : B / (ndc + A);
}

// A line point in pixel q is visible when its linear depth is no farther than
// the farthest surface of the 3x3 pixels around q plus that neighbourhood's depth
// range (the surface's own slope: a line lies on its surface, which the buffer
// samples up to a pixel away; at valleys and on grazing faces those samples are
// nearer than the line).  Background counts as infinitely far (1e30).  The
// capsules add u_depth_bias x depth.  Only fragments inside a capsule ask, so this
// costs a few percent of a full-screen pass.  nprcli/lines/vector.py repeats the
// test on the CPU for the SVG output.
float visible_depth(ivec2 q) {
    ivec2 size = textureSize(u_zbuffer, 0);
    float zmin = 1e30, zmax = -1e30;
    for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i) {
            float w = texelFetch(u_zbuffer, clamp(q + ivec2(i, j), ivec2(0), size - 1), 0).x;
            float zl = w >= 1.0 ? 1e30 : linear_depth(w);
            zmin = min(zmin, zl);
            zmax = max(zmax, zl);
        }
    return zmax + (zmax - zmin);
}

void main() {
    vec2 p = gl_FragCoord.xy;
    vec2 ab = v_b - v_a;
    float l2 = dot(ab, ab);
    float t = l2 > 1e-12 ? clamp(dot(p - v_a, ab) / l2, 0.0, 1.0) : 0.0;
    vec2 c = v_a + t * ab;
    float dist = length(p - c);
    float hw = mix(v_half.x, v_half.y, t);       // the width changes along the segment
    if (dist > hw + 0.5) discard;
    // depth along the centre line: 1/z is affine in screen space under perspective
    float z = u_ortho > 0.5 ? mix(v_depth.x, v_depth.y, t)
                            : 1.0 / mix(1.0 / v_depth.x, 1.0 / v_depth.y, t);
    float alpha = u_color[v_type].a * v_strength;
    float ink = v_strength;          // the masks' alpha: the colour's left out
    if (z > visible_depth(ivec2(floor(c))) + u_depth_bias * z) {   // hidden
        if (u_hidden == 0) discard;
        if (u_hidden_layers > 0 && z > second_layer(ivec2(floor(c))) * (1.0 + u_depth_bias)) discard;
        hw *= u_hidden_width;
        alpha *= u_hidden_alpha;
        ink *= u_hidden_alpha;
        if (u_hidden == 2) {
            // dashes follow the distance along the stroke: even across its segments
            if (fract(mix(v_s.x, v_s.y, t) / u_dash) >= 0.5) discard;
        }
    }
    // thin lines keep their ink: below a pixel, coverage is the width
    float shape = hw < 0.5 ? clamp(1.0 - dist, 0.0, 1.0) * 2.0 * hw : clamp(hw + 0.5 - dist, 0.0, 1.0);
    float cov = shape * alpha;
#if defined LINES_MASKS
    float mcov = shape * ink;
    if (cov <= 0.0 && mcov <= 0.0) discard;
    o_mask0 = vec4(equal(ivec4(v_type), u_mask_types[0])) * mcov;
#if LINES_MASKS > 1
    o_mask1 = vec4(equal(ivec4(v_type), u_mask_types[1])) * mcov;
#endif
#if LINES_MASKS > 2
    o_mask2 = vec4(equal(ivec4(v_type), u_mask_types[2])) * mcov;
#endif
#if LINES_MASKS > 3
    o_mask3 = vec4(equal(ivec4(v_type), u_mask_types[3])) * mcov;
#endif
#else
    if (cov <= 0.0) discard;
#endif
    o_color = vec4(u_color[v_type].rgb * cov, cov);
}
#endif
#endif
