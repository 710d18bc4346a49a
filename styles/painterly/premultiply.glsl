// The reference for the coherent painter: straight alpha -> premultiplied, so its mip
// levels blur colour and coverage together (colour / coverage = a normalised
// convolution that never mixes in the background).
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D u_src;
out vec4 o_color;
void main() {
    vec4 c = clamp(fetch(u_src, pixel()), 0.0, 1.0);
    o_color = vec4(c.rgb * c.a, c.a);
}
#endif
