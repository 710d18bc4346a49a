// Image-space edge detection over G-buffer attributes (Saito & Takahashi 1990;
// the tutorial's "edge detection on multiple attributes").  Each attribute has
// its own operator response and threshold; callers combine the per-attribute
// results (the outline with a weighted vote, the `edges` style with a weighted
// sum), because edges on a single attribute miss some.
//
// Neighbourhoods are 3x3 arrays s[0..8], row-major, s[4] = centre; element
// k = 3j + i sits at offset (i - 1, 1 - j) from the centre (GL y up), so s[6] and
// s[8] are the lower-left and lower-right neighbours.
//
// Operators (op):
//   EDGE_ROBERTS: the tutorial's cross, |c - lower-left| + |c - lower-right|;
//                 one pixel wide, on one side of the discontinuity
//   EDGE_SOBEL:   gradient magnitude of the 3x3 Sobel kernels, scaled so a unit
//                 step gives a response of 1; two pixels wide, on both sides
//
// Pixels outside the object's coverage take the centre's values, so the
// silhouette against the background is its own test (edge_silhouette).

const int EDGE_SOBEL = 0;
const int EDGE_ROBERTS = 1;

float edge_response(float s[9], int op) {
    if (op == EDGE_ROBERTS)
        return abs(s[4] - s[6]) + abs(s[4] - s[8]);
    float gx = (s[2] + 2.0 * s[5] + s[8]) - (s[0] + 2.0 * s[3] + s[6]);
    float gy = (s[6] + 2.0 * s[7] + s[8]) - (s[0] + 2.0 * s[1] + s[2]);
    return 0.25 * sqrt(gx * gx + gy * gy);
}

float edge_response3(vec3 v[9], int op) {
    float a[9]; float b[9]; float c[9];
    for (int i = 0; i < 9; ++i) { a[i] = v[i].x; b[i] = v[i].y; c[i] = v[i].z; }
    float ea = edge_response(a, op), eb = edge_response(b, op), ec = edge_response(c, op);
    return sqrt(ea * ea + eb * eb + ec * ec);
}

// Soft threshold so supersampling turns the step into an antialiased edge.
float edge_step(float response, float threshold) {
    return smoothstep(threshold * 0.8, threshold * 1.25, response);
}

ivec2 edge_offset(int k) { return ivec2(k % 3 - 1, 1 - k / 3); }

// Does neighbour k take part in operator op?  (Roberts reads only the centre and
// its two lower diagonal neighbours.)
bool edge_tap(int k, int op) { return op != EDGE_ROBERTS || k == 6 || k == 8; }

// The 3x3 neighbourhood's texel coordinates, clamped to the target once for every
// attribute (all G-buffer targets have the same size).
void edge_coords(ivec2 p, ivec2 size, out ivec2 q[9]) {
    for (int k = 0; k < 9; ++k) q[k] = clamp(p + edge_offset(k), ivec2(0), size - 1);
}

// The same at a coarser grid: output pixel p samples the supersampled G-buffer at the
// centre of its stride x stride block, and its neighbours one block away.
void edge_coords_stride(ivec2 p, ivec2 size, int stride, out ivec2 q[9]) {
    ivec2 c = p * stride + stride / 2;
    for (int k = 0; k < 9; ++k) q[k] = clamp(c + edge_offset(k) * stride, ivec2(0), size - 1);
}

// Coverage, view-space normals and linear depths of the neighbourhood, all from
// gbuffer.normal (xyz normal, w linear depth, 0 = background): one fetch per
// neighbour serves three attributes.  Outside pixels get the centre's values.
void edge_gather(sampler2D normal_tex, ivec2 q[9], out float cov[9], out vec3 nrm[9], out float dep[9]) {
    for (int k = 0; k < 9; ++k) {
        vec4 t = texelFetch(normal_tex, q[k], 0);
        cov[k] = t.w > 0.0 ? 1.0 : 0.0;
        nrm[k] = t.xyz;
        dep[k] = t.w;
    }
    for (int k = 0; k < 9; ++k) if (cov[k] < 0.5) { nrm[k] = nrm[4]; dep[k] = dep[4]; }
}

// 1 where the centre and a neighbour differ in coverage (object vs background).
float edge_silhouette(float cov[9], int op) {
    bool inside = cov[4] > 0.5;
    for (int k = 0; k < 9; ++k)
        if (edge_tap(k, op) && (cov[k] > 0.5) != inside) return 1.0;
    return 0.0;
}

float edge_normal(vec3 nrm[9], int op) { return edge_response3(nrm, op); }

// Depth discontinuities, independent of the mesh's distance and scale: the
// operator runs on depth relative to the centre's (a jump of 0.1 = 10 % of the
// viewing distance at any distance), and the response is multiplied by the
// centre's N.V.  A plane tilted by theta changes relative depth by about
// (pixel angle) x tan(theta) per pixel; times cos(theta) that is at most the
// pixel angle, so slanted and grazing faces give no false edges at any
// resolution while true discontinuities keep their full size.
float edge_depth(float dep[9], float ndv, int op) {
    float dc = max(dep[4], 1e-6);
    float d[9];
    for (int k = 0; k < 9; ++k) d[k] = dep[k] / dc;
    return edge_response(d, op) * max(abs(ndv), 0.05);
}

// Object (x) and material (y) id borders: 1 where a covered neighbour of the
// operator's footprint has another id.
vec2 edge_ids(sampler2D ids_tex, ivec2 q[9], float cov[9], int op) {
    vec2 ic = texelFetch(ids_tex, q[4], 0).xy;
    vec2 e = vec2(0.0);
    for (int k = 0; k < 9; ++k) {
        if (k == 4 || cov[k] < 0.5 || !edge_tap(k, op)) continue;
        e = max(e, vec2(notEqual(texelFetch(ids_tex, q[k], 0).xy, ic)));
    }
    return e;
}

// Final colour as intensity (RGB weights 0.3 / 0.59 / 0.11, the tutorial's).
float edge_intensity(sampler2D color_tex, ivec2 q[9], float cov[9], int op) {
    float c[9];
    float cc = luminance(texelFetch(color_tex, q[4], 0).rgb);
    for (int k = 0; k < 9; ++k)
        c[k] = (cov[k] > 0.5 && edge_tap(k, op)) ? luminance(texelFetch(color_tex, q[k], 0).rgb) : cc;
    return edge_response(c, op);
}
