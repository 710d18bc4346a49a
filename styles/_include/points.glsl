// The `points` pass kind (nprcli/passes/points.py): stipple dots, one GL point per
// point of the mesh's blue-noise hierarchy.
//
// Vertex stage, once per point: project it; look up the tone at its pixel
// (gbuffer.light); keep it where its rank is below the share of the hierarchy that
// gives the tone's dot density on screen there, and where it is visible (its depth
// within the local depth slope of the geometry pass's depth buffer: a whole dot is
// either drawn or not, never cut by the surface it lies on).  The density on screen
// of the first q of the points is q x u_density / (s^2 cos) per internal pixel^2
// (s = internal pixels per model unit at the point's depth, cos = N.V), so the rank
// threshold is coverage x s^2 x cos / (u_density x dot area).
// Fragment stage: an antialiased disc of u_radius internal pixels, premultiplied.
#include "common.glsl"

#if defined VERTEX_SHADER
in vec3 in_position;
in float in_rank;
uniform sampler2D gbuffer_light;     // y = lit intensity, z = N.V
uniform sampler2D u_zbuffer;         // window depth
uniform float u_density;             // points of the whole set per model unit^2
uniform float u_radius;              // dot radius, internal pixels, in the lightest tone
uniform float u_dot_size_shadow;     // factor on the radius in the darkest tone
uniform float u_dot_ink;             // coverage in the darkest tone
uniform float u_exposure;
uniform float u_gray_threshold;
flat out vec2 v_center;
flat out float v_radius;
const float TOUCH = 0.45;    // coverage at which blue-noise dots start to touch
const float TONE_GAMMA = 0.7;

void cull() { gl_Position = vec4(2.0, 2.0, 2.0, 1.0); gl_PointSize = 1.0; v_radius = 0.0; }

void main() {
    vec4 view = u_view * (u_model * vec4(in_position, 1.0));
    vec4 clip = u_proj * view;
    vec3 ndc = clip.xyz / clip.w;
    v_center = (ndc.xy * 0.5 + 0.5) * u_resolution;
    ivec2 p = ivec2(floor(v_center));
    ivec2 size = ivec2(u_resolution);
    if (clip.w <= 0.0 || any(lessThan(p, ivec2(0))) || any(greaterThanEqual(p, size))) { cull(); return; }
    float zc = texelFetch(u_zbuffer, p, 0).x;
    if (zc >= 1.0) { cull(); return; }
    // the surface's depth slope around p: a point on it is within ~0.7 px of p's centre
    float slope = 0.0;
    ivec2 nb[4] = ivec2[4](ivec2(1, 0), ivec2(-1, 0), ivec2(0, 1), ivec2(0, -1));
    for (int i = 0; i < 4; ++i) {
        float z = texelFetch(u_zbuffer, clamp(p + nb[i], ivec2(0), size - 1), 0).x;
        if (z < 1.0) slope = max(slope, abs(z - zc));
    }
    float wz = ndc.z * 0.5 + 0.5;
    if (wz > zc + slope + 1e-5) { cull(); return; }
    vec4 g = texelFetch(gbuffer_light, p, 0);
    float lit = clamp(g.y * u_exposure, 0.0, 1.0);
    if (lit >= u_gray_threshold) { cull(); return; }
    // the tone curve: separate dots on white read lighter than their coverage
    float dark = pow((u_gray_threshold - lit) / max(u_gray_threshold, 1e-3), TONE_GAMMA);
    float r = u_radius * (1.0 + (u_dot_size_shadow - 1.0) * dark);
    float s = 0.5 * u_resolution.y * u_proj[1][1] / (u_ortho > 0.5 ? 1.0 : -view.z);
    // on a slanted surface the dots come closer across the slant: cap the coverage there
    // so that they keep the spacing they have face-on at the touching limit
    float cosv = max(abs(g.z), 0.02);
    float cov = min(u_dot_ink * dark, max(u_dot_ink, TOUCH) * cosv);
    float q = cov * s * s * cosv / (u_density * 3.14159265 * r * r);
    if (in_rank >= q) { cull(); return; }
    v_radius = r;
    gl_Position = vec4(ndc.xy, 0.0, 1.0);
    gl_PointSize = 2.0 * r + 2.0;
}
#endif

#if defined FRAGMENT_SHADER
flat in vec2 v_center;
flat in float v_radius;
uniform vec4 u_ink;
out vec4 o_color;
void main() {
    float cov = clamp(v_radius + 0.5 - length(gl_FragCoord.xy - v_center), 0.0, 1.0);
    if (cov <= 0.0) discard;
    float a = cov * u_ink.a;
    o_color = vec4(u_ink.rgb * a, a);
}
#endif
