// Painterly strokes (Hertzmann 1998) rasterised on the GPU.  The CPU turns each
// stroke's B-spline into a ribbon of quads with mitred joints (so consecutive
// quads never overlap) and two round caps; `off` is the fragment's offset from the
// stroke's centre line in pixels, so coverage is exact for straight pieces and
// caps and antialiased over one pixel.  Every stroke has its own depth, drawn with
// a GREATER test: a stroke blends at most once per pixel even where its ribbon
// folds, as a real brush would lay paint once.
#include "common.glsl"

#if defined VERTEX_SHADER
in vec2 in_pos;        // pixels, x right, y down
in vec2 in_off;        // offset from the centre line, pixels
in float in_radius;
in vec4 in_color;      // rgb, a = opacity
in float in_depth;
uniform vec2 u_target; // target size in pixels
out vec2 v_off;
flat out float v_radius;
flat out vec4 v_color;
void main() {
    v_off = in_off;
    v_radius = in_radius;
    v_color = in_color;
    // rows run downwards in the planner's pixels, GL's y upwards
    vec2 ndc = vec2(in_pos.x / u_target.x * 2.0 - 1.0, 1.0 - in_pos.y / u_target.y * 2.0);
    gl_Position = vec4(ndc, in_depth * 2.0 - 1.0, 1.0);
}
#endif

#if defined FRAGMENT_SHADER
in vec2 v_off;
flat in float v_radius;
flat in vec4 v_color;
uniform int u_clip;
uniform sampler2D gbuffer_normal;  // w = linear depth, 0 on the background
uniform float u_gscale;            // G-buffer pixels per target pixel
uniform float u_bleed;             // G-buffer pixels
out vec4 o_color;

bool on_object(vec2 gp) {
    return texelFetch(gbuffer_normal, clamp(ivec2(gp), ivec2(0), textureSize(gbuffer_normal, 0) - 1), 0).w > 0.0;
}

void main() {
    float cov = clamp(v_radius + 0.5 - length(v_off), 0.0, 1.0) * v_color.a;
    if (cov <= 0.0) discard;
    if (u_clip == 1) {
        vec2 gp = gl_FragCoord.xy * u_gscale;
        if (!on_object(gp)) {
            // bleeding: allowed near the object (eight directions at the bleed distance and half of it)
            bool near = false;
            if (u_bleed > 0.0)
                for (int i = 0; i < 8 && !near; ++i) {
                    vec2 d = vec2(cos(float(i) * 0.7853982), sin(float(i) * 0.7853982));
                    near = on_object(gp + d * u_bleed) || on_object(gp + d * 0.5 * u_bleed);
                }
            if (!near) discard;
        }
    }
    o_color = vec4(v_color.rgb, cov);
}
#endif
