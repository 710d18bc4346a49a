// Final pass: box-filter the supersampled `out` target down to the output size
// (premultiplied, so antialiased edges over a transparent background keep the
// right colour), composite over the background, and flip rows so the readback is
// already top-down.
// With OVERLAY: the premultiplied layer the last pass left (the lines' strokes) over
// each sample of `out` before the box filter -- the composite that pass would otherwise
// run as a full-screen pass of its own.
// With OUTLINE (the outline at the output size): the vertical distance pass of the
// outline's transform (styles/_include/distance.glsl) and its antialiased coverage,
// composited over the resolved colour before the background.
#include "common.glsl"
#ifdef OUTLINE
#include "distance.glsl"
#endif
#if defined FRAGMENT_SHADER
uniform sampler2D u_src;
#ifdef OVERLAY
uniform sampler2D u_overlay;        // internal size, premultiplied
#endif
// FACTOR: internal pixels per output pixel, a compile-time constant (the loops unroll;
// at 1 the resolve is one fetch)
#ifdef OUTLINE
uniform sampler2D u_outline_dist;   // output size, GL rows (not flipped)
uniform float u_half_width;         // output pixels
uniform vec4 u_color;
#endif
out vec4 o_color;
void main() {
    ivec2 size = textureSize(u_src, 0);
    ivec2 dst = ivec2(gl_FragCoord.xy);
    ivec2 base = ivec2(dst.x * FACTOR, size.y - (dst.y + 1) * FACTOR);
    vec4 acc = vec4(0.0);
    for (int j = 0; j < FACTOR; ++j)
        for (int i = 0; i < FACTOR; ++i) {
            vec4 c = texelFetch(u_src, base + ivec2(i, j), 0);
            c = clamp(c, 0.0, 1.0);
#ifdef OVERLAY
            vec4 l = texelFetch(u_overlay, base + ivec2(i, j), 0);
            acc += l + vec4(c.rgb * c.a, c.a) * (1.0 - l.a);
#else
            acc += vec4(c.rgb * c.a, c.a);
#endif
        }
    acc /= float(FACTOR * FACTOR);
#ifdef OUTLINE
    ivec2 q = ivec2(dst.x, textureSize(u_outline_dist, 0).y - 1 - dst.y);
    // both-sided edges straddle the discontinuity; one-sided ones are a pixel on its side
    float cov = max(clamp(u_half_width - window_distance(u_outline_dist, q, RADIUS), 0.0, 1.0),
                    clamp(u_half_width + 0.5 - window_distance2(u_outline_dist, q, RADIUS), 0.0, 1.0)) * u_color.a;
    acc = vec4(acc.rgb * (1.0 - cov) + u_color.rgb * cov, acc.a * (1.0 - cov) + cov);
#endif
    vec4 bg = u_background;
    // composite premultiplied source over straight background
    float a = acc.a + bg.a * (1.0 - acc.a);
    vec3 rgb = acc.rgb + bg.rgb * bg.a * (1.0 - acc.a);
    o_color = a > 0.0 ? vec4(rgb / a, a) : vec4(0.0);
}
#endif
