// The coherent painter's view of the surface at the canvas size: the G-buffer's view
// normal and linear depth at the centre of each canvas pixel's block of internal
// pixels, so the per-fragment clip tests of the strokes read a small texture in order.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;
uniform int u_factor;
out vec4 o_color;
void main() { o_color = fetch(gbuffer_normal, pixel() * u_factor + u_factor / 2); }
#endif
