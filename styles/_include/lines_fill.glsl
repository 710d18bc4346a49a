// The paper under the lines: the object filled with `fill` (optionally shaded by
// the lit intensity), transparent around it.  A fill with alpha 0 leaves only the
// lines, floating over the background.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_light;   // y = lit intensity
uniform sampler2D gbuffer_normal;  // w = linear depth, 0 = background
uniform vec4 u_fill;
uniform float u_fill_shading;
out vec4 o_color;
void main() {
    ivec2 p = pixel();
    float cov = fetch(gbuffer_normal, p).w;
#if PARAM_FILL_SHADING_ZERO   // a compile-time constant: a flat fill renders no light target
    vec3 c = u_fill.rgb;
#else
    float lit = clamp(fetch(gbuffer_light, p).y, 0.0, 1.0);
    vec3 c = u_fill.rgb * mix(1.0, lit, u_fill_shading);
#endif
    o_color = cov > 0.0 ? vec4(c, u_fill.a) : vec4(0.0);
}
#endif
