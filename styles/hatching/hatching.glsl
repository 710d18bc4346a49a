// Hatching.  direction = curvature: paper here, the strokes are the `hatch` pass that
// follows (nprcli/passes/hatch.py); uv / axes: the tonal-art-map pass
// (styles/_include/tam_pass.glsl), through the mesh's UVs or object-space axes.
uniform int u_direction;
#define TAM_OWN_MAIN 1
#define TAM_INK 1
#define TAM_USE_UV (u_direction == DIRECTION_UV)
#include "tam_pass.glsl"
#if defined FRAGMENT_SHADER
out vec4 o_color;
void main() {
    ivec2 p = pixel();
    if (u_direction != DIRECTION_CURVATURE) { o_color = tam_shade(p); return; }
    o_color = fetch(gbuffer_position, p).w < 0.5 ? vec4(0.0) : vec4(u_paper.rgb, 1.0);
}
#endif
