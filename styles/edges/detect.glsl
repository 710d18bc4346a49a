// The `edges` style, step 1: edge detection on several G-buffer attributes --
// final colour as intensity, object id, material id, normal, linear depth -- each
// with its own threshold and weight, combined into one edge map:
//     e = clamp(sum of weight_a x step(response_a / threshold_a), 0, 1)
// so an attribute of weight 1 makes an edge on its own, weaker weights give grey
// lines that reinforce where attributes agree (styles/_include/edges.glsl).
#include "common.glsl"
#include "edges.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;
uniform sampler2D gbuffer_ids;
uniform sampler2D gbuffer_color;
uniform int u_operator;            // index into the `operator` choices (OPERATOR_*)
uniform float u_color_weight;
uniform float u_color_threshold;
uniform float u_object_weight;
uniform float u_material_weight;
uniform float u_normal_weight;
uniform float u_normal_threshold;
uniform float u_depth_weight;
uniform float u_depth_threshold;
uniform float u_silhouette_weight;
out vec4 o_edge;

void main() {
    ivec2 p = pixel();
    // the parameters are compile-time constants too (PARAM_OPERATOR, PARAM_*_ZERO): an
    // attribute of weight 0 compiles away, and the G-buffer target only it reads is not
    // rendered (the colour, by default; the ids for a mesh of one object and material)
#if PARAM_OPERATOR == OPERATOR_ROBERTS
    const int op = EDGE_ROBERTS;
#else
    const int op = EDGE_SOBEL;
#endif
    float cov[9];
    vec3 nrm[9];
    float dep[9];
    ivec2 q[9];
    edge_coords(p, textureSize(gbuffer_normal, 0), q);
    edge_gather(gbuffer_normal, q, cov, nrm, dep);
    float e = u_silhouette_weight * edge_silhouette(cov, op);
    if (cov[4] > 0.5) {
#if !PARAM_COLOR_WEIGHT_ZERO
        if (u_color_weight > 0.0)
            e += u_color_weight * edge_step(edge_intensity(gbuffer_color, q, cov, op), u_color_threshold);
#endif
#if !(PARAM_OBJECT_WEIGHT_ZERO && PARAM_MATERIAL_WEIGHT_ZERO) && !ONE_ID   // one id: no id edge
        if (u_object_weight > 0.0 || u_material_weight > 0.0)
            e += dot(vec2(u_object_weight, u_material_weight), edge_ids(gbuffer_ids, q, cov, op));
#endif
#if !PARAM_NORMAL_WEIGHT_ZERO
        if (u_normal_weight > 0.0)
            e += u_normal_weight * edge_step(edge_normal(nrm, op), u_normal_threshold);
#endif
#if !PARAM_DEPTH_WEIGHT_ZERO
        if (u_depth_weight > 0.0)
            e += u_depth_weight * edge_step(edge_depth(dep, nrm[4].z, op), u_depth_threshold);
#endif
    }
    o_edge = vec4(clamp(e, 0.0, 1.0), 0.0, 0.0, 1.0);
}
#endif
