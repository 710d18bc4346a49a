// The `dilate` pass kind (nprcli/passes/dilate.py; the `edges` and `silhouette`
// styles): thicken an edge map.  One stage per define:
//   DILATE_5TAP    the tutorial's 5-tap filter: centre + 4 neighbours summed
//                  against a threshold; where the sum reaches it the pixel takes
//                  the strongest tap, elsewhere it keeps its value
//   DILATE_DIST_H  horizontal distance to the nearest ink pixel (> 0.5) of the
//                  row, within WINDOW pixels (a define, so the loops unroll; the
//                  pass also sets it as u_window)
//   DILATE_DIST_V  with the vertical pass that is the exact Euclidean distance
//                  inside the window; antialiased coverage of a disc of radius
//                  u_half around every ink pixel
#include "common.glsl"
#include "distance.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D u_src;
out vec4 o_value;

#if defined DILATE_5TAP
uniform float u_threshold;
void main() {
    ivec2 p = pixel();
    float c = fetch(u_src, p).x;
    float l = fetch(u_src, p + ivec2(-1, 0)).x;
    float r = fetch(u_src, p + ivec2(1, 0)).x;
    float u = fetch(u_src, p + ivec2(0, 1)).x;
    float d = fetch(u_src, p + ivec2(0, -1)).x;
    float weight = c + l + r + u + d;
    float strongest = max(max(c, l), max(max(r, u), d));
    o_value = vec4(weight >= u_threshold ? strongest : c, 0.0, 0.0, 1.0);
}

#elif defined DILATE_DIST_H
void main() {
    o_value = vec4(row_distance(u_src, pixel(), WINDOW), 0.0, 0.0, 1.0);
}

#else  // DILATE_DIST_V
uniform sampler2D u_dist_h;
uniform float u_half;
void main() {
    ivec2 p = pixel();
    float cov = clamp(u_half + 0.5 - window_distance(u_dist_h, p, WINDOW), 0.0, 1.0);
    o_value = vec4(max(cov, fetch(u_src, p).x), 0.0, 0.0, 1.0);
}
#endif
#endif
