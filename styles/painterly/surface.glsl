// The painter's view of the surface at the canvas (output) size, from the G-buffer
// (u_factor internal pixels per canvas pixel):
//   the clip map -- view normal and linear depth at the centre of the pixel's block,
//      which the tracing and the strokes' clip tests read in order;
//   the ids -- object and material at the same sample (not for a mesh of one id);
//   the shape map, premultiplied by the block's coverage -- view normal xy and
//      depth, with mip levels built after this pass: blurred normals for the
//      reference's curvature (crevice) term, a normalised convolution that never mixes
//      in the background.
// Without supersampling (SHAPE_ONLY) the G-buffer's own targets are the clip map and
// the ids, and only the shape map is written.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;
#if !ONE_ID
uniform sampler2D gbuffer_ids;
#endif
uniform int u_factor;
#if SHAPE_ONLY
layout(location = 0) out vec4 o_shape;
#else
layout(location = 0) out vec4 o_clip;
layout(location = 1) out vec4 o_shape;
#if !ONE_ID
layout(location = 2) out vec4 o_ids;
#endif
#endif
void main() {
    ivec2 base = pixel() * u_factor;
#if SHAPE_ONLY
    vec4 g = fetch(gbuffer_normal, base);
    o_shape = g.w > 0.0 ? vec4(g.xy, g.w, 1.0) : vec4(0.0);
#else
    ivec2 centre = base + u_factor / 2;
    o_clip = fetch(gbuffer_normal, centre);
#if !ONE_ID
    o_ids = vec4(fetch(gbuffer_ids, centre).xy, 0.0, 1.0);
#endif
    vec4 acc = vec4(0.0);
    for (int j = 0; j < u_factor; ++j)
        for (int i = 0; i < u_factor; ++i) {
            vec4 s = fetch(gbuffer_normal, base + ivec2(i, j));
            if (s.w > 0.0) acc += vec4(s.xy, s.w, 1.0);
        }
    o_shape = acc / float(u_factor * u_factor);
#endif
}
#endif
