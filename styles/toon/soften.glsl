// The `toon` style, step 1: the lit intensity blurred over `band_smooth` pixels (a
// Gaussian sampled along eight arms, at half the output size: a smooth quantity that
// toon.glsl interpolates), only across pixels of one surface -- the walk out along an arm stops
// at a depth step or a crease -- so the bands come from a shading smooth
// enough that a scan's bumps do not break them into islands of a few pixels, at every
// image size (the blur is in pixels at a 1024-px height, never under MIN_SIGMA output
// pixels).  A CAD part's faces keep their own tones.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;   // xyz normal, w: linear depth (0 = background); supersampled
uniform sampler2D gbuffer_light;    // y: lit intensity; supersampled
uniform float u_band_smooth;        // Gaussian sigma, pixels at a 1024-px height
out vec4 o_value;

const float MIN_SIGMA = 2.0;        // output pixels
const int TAPS = 3;                 // each side; wider blurs step over pixels
const float CREASE_COS = 0.9;       // normals of two taps this far apart (25 degrees): a crease

// the supersampled G-buffer's sample at the centre of output pixel p
const int SCALE = 2;                // target pixel = SCALE output pixels (resolution = "half")

int factor() { return int(u_ssaa + 0.5) * SCALE; }

ivec2 inner(ivec2 p) {
    int s = factor();
    return p * s + ivec2(s / 2);
}

float value_at(ivec2 p) {
    return texelFetch(gbuffer_light, inner(p), 0).y;
}

void main() {
    ivec2 p = pixel();
    ivec2 size = textureSize(gbuffer_normal, 0) / factor();
    vec4 gc = texelFetch(gbuffer_normal, inner(p), 0);
    float v = value_at(p);
    if (gc.w <= 0.0) { o_value = vec4(0.0, -9.0, 0.0, 1.0); return; }    // no surface to take from
    if (u_band_smooth <= 0.0) { o_value = vec4(v, gc.z, 0.0, 1.0); return; }
    float sigma = max(u_band_smooth * u_pixel_scale / u_ssaa, MIN_SIGMA) / float(SCALE);   // target pixels
    float stride = max(1.0, floor(2.0 * sigma / float(TAPS) + 0.5));
    float sum = v, wsum = 1.0;
    for (int arm = 0; arm < 8; ++arm) {
        // eight arms (the axes and the diagonals), each walked out from the centre
        ivec2 axis = ivec2(arm == 0 || arm == 4 || arm == 5 ? 1 : (arm == 1 || arm == 6 || arm == 7 ? -1 : 0),
                           arm == 2 || arm == 4 || arm == 6 ? 1 : (arm == 3 || arm == 5 || arm == 7 ? -1 : 0));
        int s = 1;
        float len = arm < 4 ? 1.0 : 1.41421356;
        float zp = gc.w;
        vec3 np = gc.xyz;
        for (int k = 1; k <= TAPS; ++k) {
            float d = float(k) * stride;
            ivec2 q = p + axis * int(d) * s;
            d *= len;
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
    // with the normal's z: toon.glsl takes the interpolated value only where it matches
    // its own pixel's (not across a crease, a depth step or the rim, where the coarser
    // map would bleed one face into the next)
    o_value = vec4(sum / wsum, gc.z, 0.0, 1.0);
}
#endif
