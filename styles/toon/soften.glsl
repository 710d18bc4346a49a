// The `toon` style, steps 1 and 2: the lit intensity blurred over `band_smooth` pixels
// (a separable Gaussian, SOFTEN_H then SOFTEN_V, at the output size: a smooth quantity,
// interpolated by toon.glsl), only across pixels of one surface -- the walk out from a
// pixel stops at a depth step or a crease -- so the bands come from a shading smooth
// enough that a scan's bumps do not break them into islands of a few pixels, at every
// image size (the blur is in pixels at a 1024-px height, never under MIN_SIGMA output
// pixels).  A CAD part's faces keep their own tones.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;   // xyz normal, w: linear depth (0 = background); supersampled
#if defined SOFTEN_H
uniform sampler2D gbuffer_light;    // y: lit intensity; supersampled
#else
uniform sampler2D light_h;          // r: the horizontal pass's intensity, output size
#endif
uniform float u_band_smooth;        // Gaussian sigma, pixels at a 1024-px height
out vec4 o_value;

const float MIN_SIGMA = 2.0;        // output pixels
const int TAPS = 4;                 // each side; wider blurs step over pixels
const float CREASE_COS = 0.9;       // normals of two taps this far apart (25 degrees): a crease

// the supersampled G-buffer's sample at the centre of output pixel p
ivec2 inner(ivec2 p) {
    int s = int(u_ssaa + 0.5);
    return p * s + ivec2(s / 2);
}

float value_at(ivec2 p) {
#if defined SOFTEN_H
    return texelFetch(gbuffer_light, inner(p), 0).y;
#else
    return texelFetch(light_h, p, 0).r;
#endif
}

void main() {
    ivec2 p = pixel();
    ivec2 size = textureSize(gbuffer_normal, 0) / int(u_ssaa + 0.5);
    vec4 gc = texelFetch(gbuffer_normal, inner(p), 0);
    float v = value_at(p);
    if (gc.w <= 0.0 || u_band_smooth <= 0.0) { o_value = vec4(v, 0.0, 0.0, 1.0); return; }
    float sigma = max(u_band_smooth * u_pixel_scale / u_ssaa, MIN_SIGMA);     // output pixels
    float stride = max(1.0, floor(2.0 * sigma / float(TAPS) + 0.5));
#if defined SOFTEN_H
    ivec2 axis = ivec2(1, 0);
#else
    ivec2 axis = ivec2(0, 1);
#endif
    float sum = v, wsum = 1.0;
    for (int s = -1; s <= 1; s += 2) {
        float zp = gc.w;
        vec3 np = gc.xyz;
        for (int k = 1; k <= TAPS; ++k) {
            float d = float(k) * stride;
            ivec2 q = p + axis * int(d) * s;
            if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) break;
            vec4 g = texelFetch(gbuffer_normal, inner(q), 0);
            if (g.w <= 0.0 || abs(g.w - zp) > 0.02 * zp * stride || dot(g.xyz, np) < CREASE_COS) break;
            float w = exp(-0.5 * d * d / (sigma * sigma));
            sum += w * value_at(q);
            wsum += w;
            zp = g.w;
            np = g.xyz;
        }
    }
    o_value = vec4(sum / wsum, 0.0, 0.0, 1.0);
}
#endif
