// The `silhouette` style, step 1.  width mode: the silhouette one pixel thin -- the
// object's border against the background and depth discontinuities (inner silhouettes
// over farther surface), each marked on its covered, nearer side, and pixels within a
// pixel of the N.V = 0 curve, by the isophote distance N.V / |grad N.V| (gradient from
// neighbours on the same surface).  threshold mode: the tutorial's |N.V| < threshold,
// soft over `smooth`.
#include "common.glsl"
#include "edges.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;   // xyz normal, w linear depth (0 = background)
uniform sampler2D gbuffer_light;    // z = N.V
uniform int u_mode;
uniform float u_threshold;
uniform float u_smooth;
uniform float u_depth_threshold;
out vec4 o_edge;

#define WEAK_MARK 0.4     // nprcli/passes/link.py: from 0.25 a candidate, from 0.75 certain

// N.V at neighbour k if that pixel is on the same surface as the centre, else the
// centre's (its coverage and depth are already gathered)
float ndv_near(ivec2 q[9], float cov[9], float dep[9], int k, float zc, float gc) {
    if (cov[k] < 0.5 || abs(dep[k] - zc) > 0.02 * zc) return gc;
    return texelFetch(gbuffer_light, q[k], 0).z;
}

void main() {
    ivec2 p = pixel();
#if PARAM_MODE == MODE_THRESHOLD   // a compile-time constant (u_mode): one branch compiled
    {
        vec4 g = fetch(gbuffer_light, p);
        bool inside = g != vec4(0.0);
        float ndv = abs(g.z);
        float ink = u_smooth > 0.0 ? 1.0 - smoothstep(u_threshold - u_smooth, u_threshold + u_smooth, ndv)
                                   : (ndv < u_threshold ? 1.0 : 0.0);
        o_edge = vec4(inside ? ink : 0.0, 0.0, 0.0, 1.0);
        return;
    }
#else
    ivec2 q[9];
    float cov[9];
    vec3 nrm[9];
    float dep[9];
    edge_coords(p, textureSize(gbuffer_normal, 0), q);
    edge_gather(gbuffer_normal, q, cov, nrm, dep);
    float e = 0.0;
    if (cov[4] > 0.5) {
        // Seeds on one side of every discontinuity only -- the covered, nearer one --
        // so the widened line has the same width whichever way the border runs.
        // The border against the background: a 4-neighbour is uncovered.
        if (min(min(cov[1], cov[3]), min(cov[5], cov[7])) < 0.5) e = 1.0;
        // A depth jump to a farther 4-neighbour, relative to the centre's depth, seen
        // from the occluding side, whose own N.V is near 0 at its contour: compensated
        // with the neighbourhood's largest N.V (edge_depth's argument, one-sided).
        float ndv = 0.0;
        for (int k = 0; k < 9; ++k) ndv = max(ndv, abs(nrm[k].z));
        float dc = max(dep[4], 1e-6);
        float jump = 0.0;
        for (int k = 1; k < 9; k += 2) jump = max(jump, (dep[k] - dc) / dc);
        e = max(e, edge_step(jump * max(ndv, 0.05), u_depth_threshold));
        float zc = dep[4];
        float gc = abs(fetch(gbuffer_light, p).z);
        // neighbours 5, 3, 1, 7: right, left, up, down (edges.glsl's layout)
        float gx = 0.5 * (abs(ndv_near(q, cov, dep, 5, zc, gc)) - abs(ndv_near(q, cov, dep, 3, zc, gc)));
        float gy = 0.5 * (abs(ndv_near(q, cov, dep, 1, zc, gc)) - abs(ndv_near(q, cov, dep, 7, zc, gc)));
        float dist = gc / max(length(vec2(gx, gy)), 1e-6);      // internal pixels to N.V = 0
        e = max(e, dist < 0.5 ? 1.0 : 0.0);      // one pixel thin; the widening antialiases
        // Candidates (weak marks) for the link pass to join to the certain ones: depth
        // steps of a quarter of the threshold, where a scan's inner silhouette over a
        // near surface passes the test above only here and there (dashes, dot trains)
        if (e < 0.5 && edge_step(jump * max(ndv, 0.05), 0.25 * u_depth_threshold) > 0.5) e = WEAK_MARK;
    }
    o_edge = vec4(clamp(e, 0.0, 1.0), 0.0, 0.0, 1.0);
#endif
}
#endif
