// Hatching.  direction = curvature: paper here, the strokes are the `hatch` pass that
// follows (nprcli/passes/hatch.py); uv / axes: the tonal-art-map pass
// (styles/_include/tam_pass.glsl), through the mesh's UVs or object-space axes.  The
// direction is a compile-time constant (PARAM_DIRECTION): the paper compiles without the
// tonal art map, and its UV, position and object-normal targets are not rendered.
#define TAM_OWN_MAIN 1
#define TAM_INK 1
#define TAM_USE_UV (PARAM_DIRECTION == DIRECTION_UV)
#include "tam_pass.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;   // w: linear depth, 0 = background
out vec4 o_color;
void main() {
    ivec2 p = pixel();
#if PARAM_DIRECTION != DIRECTION_CURVATURE
    o_color = tam_shade(p);
#else
    o_color = fetch(gbuffer_normal, p).w > 0.0 ? vec4(u_paper.rgb, 1.0) : vec4(0.0);
#endif
}
#endif
