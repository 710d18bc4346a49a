// Stippling.  method = dots: paper here, the dots are the `points` pass that follows
// (nprcli/passes/points.py); method = tam: the tonal-art-map pass with a dot TAM
// (styles/_include/tam_pass.glsl).
// The method is a compile-time constant (PARAM_METHOD): the paper of the dots compiles
// without the tonal art map, and its UV, position and object-normal targets are not
// rendered.
#define TAM_OWN_MAIN 1
#include "tam_pass.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;   // w: linear depth, 0 = background
out vec4 o_color;
void main() {
    ivec2 p = pixel();
#if PARAM_METHOD == METHOD_TAM
    o_color = tam_shade(p);
#else
    o_color = fetch(gbuffer_normal, p).w > 0.0 ? vec4(u_paper.rgb, 1.0) : vec4(0.0);
#endif
}
#endif
