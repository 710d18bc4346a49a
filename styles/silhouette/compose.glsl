// The `silhouette` style, step 3: ink over the paper -- the widened line (width
// mode) or the tutorial's threshold band as found (threshold mode).  Outside the
// object only the ink of the line is opaque.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D sil;
uniform sampler2D sil_wide;
uniform sampler2D gbuffer_normal;
uniform int u_mode;
uniform vec4 u_ink;
uniform vec4 u_paper;
out vec4 o_color;
void main() {
    ivec2 p = pixel();
#if PARAM_MODE == MODE_THRESHOLD   // a compile-time constant (u_mode)
    float e = clamp(fetch(sil, p).x, 0.0, 1.0) * u_ink.a;
#else
    float e = clamp(fetch(sil_wide, p).x, 0.0, 1.0) * u_ink.a;
#endif
    float cov = fetch(gbuffer_normal, p).w;
    vec4 base = cov > 0.0 ? u_paper : vec4(0.0);
    float a = e + base.a * (1.0 - e);
    vec3 premul = u_ink.rgb * e + base.rgb * base.a * (1.0 - e);
    o_color = a > 0.0 ? vec4(premul / a, a) : vec4(0.0);
}
#endif
