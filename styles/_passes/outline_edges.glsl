// Outline, step 1: the combined edge map of the enabled G-buffer attributes
// (styles/_include/edges.glsl); an attribute over its threshold makes an edge.
// Defines: EDGE_DEPTH, EDGE_NORMAL, EDGE_OBJECT, EDGE_MATERIAL, EDGE_COLOR,
// EDGE_SILHOUETTE, EDGE_OP_ROBERTS; STRIDE > 1 runs at the output size over the
// supersampled G-buffer (one sample per output pixel); ONE_SIDED (the outline at the
// output size) marks silhouettes and depth jumps on one side only.
#include "common.glsl"
#include "edges.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;   // xyz normal, w linear depth (0 = background)
#if defined(EDGE_OBJECT) || defined(EDGE_MATERIAL)
uniform sampler2D gbuffer_ids;
#endif
#ifdef EDGE_COLOR
uniform sampler2D gbuffer_color;
#endif
uniform float u_depth_threshold;
uniform float u_normal_threshold;
uniform float u_color_threshold;
uniform float u_depth_weight;       // each attribute's share of an edge: the edge map is
uniform float u_normal_weight;      // clamp(sum of weight x edge, 0, 1), so weight 1 makes
uniform float u_object_weight;      // an edge on its own and lower weights need agreement
uniform float u_material_weight;
uniform float u_color_weight;
out vec4 o_edge;

#ifndef STRIDE
#define STRIDE 1
#endif
#ifdef EDGE_OP_ROBERTS
const int OP = EDGE_ROBERTS;
#else
const int OP = EDGE_SOBEL;
#endif

void main() {
    ivec2 p = pixel();
    float cov[9];
    vec3 nrm[9];
    float dep[9];
    ivec2 q[9];
    edge_coords_stride(p, textureSize(gbuffer_normal, 0), STRIDE, q);
    edge_gather(gbuffer_normal, q, cov, nrm, dep);
    // R: edges on both sides of the discontinuity; G (at the output size): edges marked on
    // one side only -- the object's side of its border, the near side of a depth jump --
    // so a one-pixel outline is one crisp pixel, not two half-covered ones
    float e = 0.0, e1 = 0.0;
#ifdef EDGE_SILHOUETTE
    // every neighbour, whatever the operator: the outline closes around the object
    float sil = edge_silhouette(cov, EDGE_SOBEL);
#ifdef ONE_SIDED
    if (cov[4] > 0.5) e1 = sil;
#else
    e = sil;
#endif
#endif
    if (cov[4] > 0.5) {
#ifdef EDGE_NORMAL
        e += u_normal_weight * edge_step(edge_normal(nrm, OP), u_normal_threshold);
#endif
#ifdef EDGE_DEPTH
        float de = u_depth_weight * edge_step(edge_depth(dep, nrm[4].z, OP), u_depth_threshold);
#ifdef ONE_SIDED
        float lo = dep[4], hi = dep[4];
        for (int k = 0; k < 9; ++k) if (cov[k] > 0.5) { lo = min(lo, dep[k]); hi = max(hi, dep[k]); }
        if (dep[4] <= 0.5 * (lo + hi)) e1 += de;      // the near side
#else
        e += de;
#endif
#endif
#if defined(EDGE_OBJECT) || defined(EDGE_MATERIAL)
        vec2 ids = edge_ids(gbuffer_ids, q, cov, OP);
#endif
#ifdef EDGE_OBJECT
        e += u_object_weight * ids.x;
#endif
#ifdef EDGE_MATERIAL
        e += u_material_weight * ids.y;
#endif
#ifdef EDGE_COLOR
        e += u_color_weight * edge_step(edge_intensity(gbuffer_color, q, cov, OP), u_color_threshold);
#endif
    }
    o_edge = vec4(clamp(e, 0.0, 1.0), clamp(e1, 0.0, 1.0), 0.0, 1.0);
}
#endif
