// The coherent painter's canvas (output size, premultiplied) to the pass's output
// (supersampled, straight alpha): each output pixel's block of internal pixels.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D canvas;
uniform int u_factor;
out vec4 o_color;
void main() {
    vec4 c = fetch(canvas, pixel() / u_factor);
    o_color = c.a > 0.0 ? vec4(c.rgb / c.a, c.a) : vec4(0.0);
}
#endif
