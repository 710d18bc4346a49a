// The `toon` style, steps 1 and 2: the lit intensity blurred over `band_smooth` pixels
// (a separable Gaussian, SOFTEN_H then SOFTEN_V), only across pixels of the same
// surface (no depth step or crease between), so that the bands come from a shading smooth enough that
// a scan's bumps do not break them into islands of a few pixels -- at every image size,
// as the blur is in pixels at a 1024-px height.  Contours and depth steps stay sharp.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;   // w: linear depth (0 = background)
#if defined SOFTEN_H
uniform sampler2D gbuffer_light;    // y: lit intensity
#else
uniform sampler2D light_h;          // r: the horizontal pass's intensity
#endif
uniform float u_band_smooth;        // Gaussian sigma, pixels at a 1024-px height
out vec4 o_value;

const float MIN_SIGMA = 2.0;        // output pixels
const int TAPS = 6;                 // each side; wider blurs step over pixels
const float CREASE_COS = 0.9;       // normals of two taps this far apart (25 degrees): a crease

float value_at(ivec2 q) {
#if defined SOFTEN_H
    return texelFetch(gbuffer_light, q, 0).y;
#else
    return texelFetch(light_h, q, 0).r;
#endif
}

void main() {
    ivec2 p = pixel();
    ivec2 size = textureSize(gbuffer_normal, 0);
    float zc = texelFetch(gbuffer_normal, p, 0).w;
    float v = value_at(p);
    if (zc <= 0.0 || u_band_smooth <= 0.0) { o_value = vec4(v, 0.0, 0.0, 1.0); return; }
    // internal pixels; never under MIN_SIGMA output pixels, so a small image has no
    // islands of a pixel or two either
    float sigma = max(u_band_smooth * u_pixel_scale, MIN_SIGMA * u_ssaa);
    float stride = max(1.0, floor(2.0 * sigma / float(TAPS)));
#if defined SOFTEN_H
    ivec2 axis = ivec2(1, 0);
#else
    ivec2 axis = ivec2(0, 1);
#endif
    float sum = v, wsum = 1.0;
    vec3 nc = texelFetch(gbuffer_normal, p, 0).xyz;
    for (int s = -1; s <= 1; s += 2) {
        // walk out from the centre; stop at a depth step or a crease (the render
        // normals are split there: a jump between one tap and the next)
        float zp = zc;
        vec3 np = nc;
        for (int k = 1; k <= TAPS; ++k) {
            float d = float(k) * stride;
            ivec2 q = p + axis * int(d) * s;
            if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, size))) break;
            vec4 g = texelFetch(gbuffer_normal, q, 0);
            if (g.w <= 0.0 || abs(g.w - zp) > 0.02 * zp || dot(g.xyz, np) < CREASE_COS) break;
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
