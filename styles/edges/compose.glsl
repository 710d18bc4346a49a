// The `edges` style, step 3: ink the (dilated) edge map over the paper.  Inside
// the object the paper is `paper`, optionally mixed with the shaded colour;
// outside it stays transparent except for the ink of silhouette edges.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D edges_wide;
uniform sampler2D gbuffer_normal;
uniform sampler2D gbuffer_color;
uniform vec4 u_ink;
uniform vec4 u_paper;
uniform float u_shading;
out vec4 o_color;
void main() {
    ivec2 p = pixel();
    float e = clamp(fetch(edges_wide, p).x, 0.0, 1.0) * u_ink.a;
    float cov = fetch(gbuffer_normal, p).w;
#if PARAM_SHADING_ZERO   // a compile-time constant: plain paper renders no colour target
    vec4 base = cov > 0.0 ? u_paper : vec4(0.0);
#else
    vec3 shaded = fetch(gbuffer_color, p).rgb;
    vec4 base = cov > 0.0 ? vec4(mix(u_paper.rgb, shaded, u_shading), u_paper.a) : vec4(0.0);
#endif
    float a = e + base.a * (1.0 - e);
    vec3 premul = u_ink.rgb * e + base.rgb * base.a * (1.0 - e);
    o_color = a > 0.0 ? vec4(premul / a, a) : vec4(0.0);
}
#endif
