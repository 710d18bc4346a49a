// Layers' line masks (--layers) on a GPU: one of the lines' mask attachments (four line
// types, one a channel, at the internal size) split into a target per channel at the
// output size, box-filtered and rows flipped, so each read-back is already a mask file's
// pixels (nprcli/pipeline/layers.py does the same on the CPU, the same bytes): the sum of
// each SSAA x SSAA block of 8-bit values, its mean rounded half to even (as np.round).
// Four outputs always, whatever the group's count (the extra ones are not read).
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D u_mask;
layout(location = 0) out float o_mask0;
layout(location = 1) out float o_mask1;
layout(location = 2) out float o_mask2;
layout(location = 3) out float o_mask3;
void main() {
    ivec2 size = textureSize(u_mask, 0) / SSAA;
    ivec2 p = ivec2(int(gl_FragCoord.x), size.y - 1 - int(gl_FragCoord.y)) * SSAA;
    ivec4 sum = ivec4(0);
    for (int j = 0; j < SSAA; ++j)
        for (int i = 0; i < SSAA; ++i)
            sum += ivec4(round(texelFetch(u_mask, p + ivec2(i, j), 0) * 255.0));
    const int n = SSAA * SSAA;
    ivec4 q = sum / n;
    ivec4 twice = 2 * (sum - q * n);
    ivec4 up = ivec4(greaterThan(twice, ivec4(n))) | (ivec4(equal(twice, ivec4(n))) & (q & 1));
    vec4 m = vec4(q + up) / 255.0;
    o_mask0 = m.x;
    o_mask1 = m.y;
    o_mask2 = m.z;
    o_mask3 = m.w;
}
#endif
