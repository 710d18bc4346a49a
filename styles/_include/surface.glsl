// Surface texture coordinates for styles that texture the surface (hatching,
// stippling, charcoal, object-space screens).
//
// The mesh's own UVs are used where it has them (gbuffer.uv.z = 1).  Elsewhere an
// object-space triplanar projection: three planar projections of the unit-sphere
// model position, blended by the object-space normal, so the pattern sticks to the
// surface in turntables.  The trade-off: on UV-less meshes strokes follow the
// model's axes rather than its curvature, and soft blends show where the
// projections meet on 45-degree slopes (sharpness `tri_sharp` narrows them).
//
// Screen-space derivatives come from one-sided differences of the G-buffer with
// the neighbour on the same surface (not the 2x2 quad), so mip selection stays
// right at silhouettes and UV seams.

// One-sided difference of a G-buffer attribute (w = coverage) along `dir`,
// choosing the side that stays on the surface and jumps least.
vec4 surface_diff(sampler2D t, ivec2 p, ivec2 dir) {
    vec4 c = fetch(t, p);
    vec4 f = fetch(t, p + dir);
    vec4 b = fetch(t, p - dir);
    vec4 df = f - c, db = c - b;
    bool okf = f.w > 0.5, okb = b.w > 0.5;
    if (okf && okb) return dot(df.xyz, df.xyz) < dot(db.xyz, db.xyz) ? df : db;
    if (okf) return df;
    if (okb) return db;
    return vec4(0.0);
}

struct Tri { vec2 uv[3]; vec2 dx[3]; vec2 dy[3]; vec3 w; };

// Triplanar set-up from object position/normal G-buffers; scale = tiles per model unit.
Tri triplanar_setup(sampler2D pos_tex, sampler2D nrm_tex, ivec2 p, float scale, float tri_sharp) {
    Tri t;
    vec3 pos = fetch(pos_tex, p).xyz * scale;
    vec3 n = fetch(nrm_tex, p).xyz;
    vec3 dpx = surface_diff(pos_tex, p, ivec2(1, 0)).xyz * scale;
    vec3 dpy = surface_diff(pos_tex, p, ivec2(0, 1)).xyz * scale;
    vec3 w = pow(abs(n), vec3(tri_sharp));
    t.w = w / max(w.x + w.y + w.z, 1e-6);
    t.uv[0] = pos.zy; t.dx[0] = dpx.zy; t.dy[0] = dpy.zy;
    t.uv[1] = pos.xz; t.dx[1] = dpx.xz; t.dy[1] = dpy.xz;
    t.uv[2] = pos.xy; t.dx[2] = dpx.xy; t.dy[2] = dpy.xy;
    return t;
}

vec4 triplanar_sample(sampler2D tex, Tri t) {
    vec4 acc = vec4(0.0);
    for (int i = 0; i < 3; ++i)
        if (t.w[i] > 0.001) acc += t.w[i] * textureGrad(tex, t.uv[i], t.dx[i], t.dy[i]);
    return acc;
}

// The mesh-UV case: coordinates and gradients from gbuffer.uv.
void uv_setup(sampler2D uv_tex, ivec2 p, float scale, out vec2 uv, out vec2 dx, out vec2 dy) {
    uv = fetch(uv_tex, p).xy * scale;
    dx = surface_diff(uv_tex, p, ivec2(1, 0)).xy * scale;
    dy = surface_diff(uv_tex, p, ivec2(0, 1)).xy * scale;
}

bool has_mesh_uv(sampler2D uv_tex, ivec2 p) { return fetch(uv_tex, p).z > 0.5; }

// Smooth value noise in [0, 1] (trilinear over a seeded integer lattice, smoothstep
// weights); object-space coordinates, so it sticks to the surface.
float vnoise(vec3 x) {
    vec3 i = floor(x), f = fract(x);
    f = f * f * (3.0 - 2.0 * f);
    uvec3 c = uvec3(ivec3(i) + 4096);
    float n000 = hash12(c.xy, c.z), n100 = hash12(c.xy + uvec2(1, 0), c.z);
    float n010 = hash12(c.xy + uvec2(0, 1), c.z), n110 = hash12(c.xy + uvec2(1, 1), c.z);
    float n001 = hash12(c.xy, c.z + 1u), n101 = hash12(c.xy + uvec2(1, 0), c.z + 1u);
    float n011 = hash12(c.xy + uvec2(0, 1), c.z + 1u), n111 = hash12(c.xy + uvec2(1, 1), c.z + 1u);
    return mix(mix(mix(n000, n100, f.x), mix(n010, n110, f.x), f.y),
               mix(mix(n001, n101, f.x), mix(n011, n111, f.x), f.y), f.z);
}
