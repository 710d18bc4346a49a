// Stippling.  method = dots: paper here, the dots are the `points` pass that follows
// (nprcli/passes/points.py); method = tam: the tonal-art-map pass with a dot TAM
// (styles/_include/tam_pass.glsl).
#define TAM_OWN_MAIN 1
#include "tam_pass.glsl"
#if defined FRAGMENT_SHADER
uniform int u_method;
out vec4 o_color;
void main() {
    ivec2 p = pixel();
    if (u_method == METHOD_TAM) { o_color = tam_shade(p); return; }
    o_color = fetch(gbuffer_position, p).w < 0.5 ? vec4(0.0) : vec4(u_paper.rgb, 1.0);
}
#endif
