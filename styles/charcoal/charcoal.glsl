// Charcoal after Majumder & Gopi 2002: the contrast operator acts on the tone, and the
// noise it acts on is the paper.
//   t  = I'^p, I' the lit intensity with reflected light on the shadow side
//   n  = the paper's tooth (page space, uniform heights) dragged along the strokes
//        on the surface (streaks along the form, from the phases pass; on UVs the
//        streak texture, uniform at every mip level), kept
//        uniform by the exact CDF of their weighted sum
//   c  = clamp(k (n - t) + 1/2): charcoal sits on the tooth higher than the tone;
//        its mean over the tooth is 1 - t, so the tone is kept, only broken up
//   v  = mix(1 - c, t, smudge)   smudging with the contrast-enhanced model
// No smooth field is thresholded (the iso-contour rings of a CET over smooth noise),
// the tooth shows on the paper around the object too, and no outline (closure).
#include "common.glsl"
#include "surface.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_light;
uniform sampler2D gbuffer_uv;
uniform sampler2D gbuffer_position;
uniform sampler2D gbuffer_objnormal;
uniform sampler2D u_streaks;
uniform sampler2D u_streak_field;   // streaks along the form (charcoal_streaks.glsl); a = 0: not drawn
uniform sampler2D u_paper_tex;
uniform float u_contrast;
uniform float u_white;
uniform float u_smudge;
uniform float u_grain;
uniform float u_strokes;
uniform float u_stroke_scale;
uniform float u_stroke_angle;
uniform float u_reflected;
uniform float u_cet_contrast;
uniform float u_grain_scale;
uniform bool u_use_uv;
uniform vec4 u_ink;
uniform vec4 u_paper;
out vec4 o_color;

// The CDF of a*g + b*s for independent g, s uniform in (0, 1), a + b = 1: maps the
// weighted sum back to a uniform value.
float uniform_sum(float g, float s, float b) {
    float a = 1.0 - b;
    float lo = min(a, b), hi = max(a, b);
    float x = a * g + b * s;
    if (lo < 1e-3) return x;
    if (x < lo) return x * x / (2.0 * a * b);
    if (x < hi) return (x - 0.5 * lo) / hi;
    float y = 1.0 - x;
    return 1.0 - y * y / (2.0 * a * b);
}

float streak_at(vec2 st, vec2 dx, vec2 dy, mat2 rot) {
    return textureGrad(u_streaks, rot * st, rot * dx, rot * dy).r;
}

void main() {
    ivec2 p = pixel();
    // the paper's tooth: fixed to the page, at least one internal pixel per texel (finer
    // than an output pixel the resolve averages it, as a smaller image would)
    vec2 gsize = vec2(textureSize(u_paper_tex, 0));
    float texel = max(u_grain_scale * u_pixel_scale, 1.0);
    float g = texture(u_paper_tex, gl_FragCoord.xy / (texel * gsize)).r;
    // the tooth seen on bare paper: its fine heights and the same heights 3x coarser
    float g3 = texture(u_paper_tex, gl_FragCoord.xy / (3.0 * max(u_grain_scale * u_pixel_scale, u_ssaa) * gsize)
                       + 0.37).r;
    float relief = 1.0 + u_grain * (0.08 * (g - 0.5) + 0.1 * (g3 - 0.5));
    if (fetch(gbuffer_position, p).w < 0.5) {
        o_color = u_background.a > 0.0 ? vec4(u_background.rgb * relief, 1.0) : vec4(0.0);
        return;
    }
    vec4 L = fetch(gbuffer_light, p);
    float I = clamp(L.y, 0.0, 1.0);
    // reflected light: the shadow side lightens towards its outline, so it keeps its shape
    float shadow = 1.0 - smoothstep(-0.1, 0.15, L.x);
    float rim = 1.0 - clamp(L.z, 0.0, 1.0);
    I += u_reflected * shadow * rim * rim * (1.0 - I);
    // lit faces keep the paper's white: intensities above u_white are bare paper
    float t = pow(clamp(I / u_white, 0.0, 1.0), u_contrast);

    float c = cos(radians(u_stroke_angle)), sn = sin(radians(u_stroke_angle));
    mat2 rot = mat2(c, -sn, sn, c);          // texture x (the streaks) turned by stroke_angle
    float s = 0.0;
    bool by_uv = false;
#if PARAM_USE_UV    // a compile-time constant: without it the UV target is not rendered
    by_uv = has_mesh_uv(gbuffer_uv, p);
    if (by_uv) {
        vec2 uv, dx, dy;
        uv_setup(gbuffer_uv, p, u_stroke_scale * u_uv_density, uv, dx, dy);
        s = streak_at(uv, dx * u_pixel_scale, dy * u_pixel_scale, rot);
    }
#endif
    // the streaks along the form (the phases pass before); where it drew no surface (a
    // pixel of the rim the output-size field missed) a middle value.  No triplanar
    // fallback: a CPU rasteriser runs both sides of a branch, so it cost every pixel
    if (!by_uv) {
        vec4 sf = fetch(u_streak_field, p / max(int(u_ssaa), 1));    // (at the output size)
        s = sf.a > 0.5 ? sf.r : 0.5;
    }
    float n = uniform_sum(g, s, u_strokes);
    float cov = clamp(u_cet_contrast * (n - t) + 0.5, 0.0, 1.0);
    float v = mix(1.0 - cov, t, u_smudge);
    o_color = vec4(mix(u_ink.rgb, u_paper.rgb * relief, v), 1.0);
}
#endif
