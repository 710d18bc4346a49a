// Outline, step 2: horizontal distance to the nearest edge pixel of the row
// within RADIUS (a define, so the loop unrolls); step 3 completes the exact
// Euclidean distance transform (styles/_include/distance.glsl).
#include "common.glsl"
#include "distance.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D edges;
out vec4 o_dist;
void main() {
    // R: both-sided edges; G: one-sided edges (the outline at the output size)
    o_dist = vec4(row_distance(edges, pixel(), RADIUS), row_distance2(edges, pixel(), RADIUS), 0.0, 1.0);
}
#endif
