// The `points` pass kind (nprcli/passes/points.py): stipple dots, one GL point per
// point of the mesh's blue-noise hierarchy.
//
// Vertex stage, once per point: project it; look up the tone at its pixel
// (gbuffer.light); keep it where its rank is below the share of the hierarchy that
// gives the tone's dot density on screen there, and where it is visible (its depth
// within the local depth slope of the geometry pass's depth buffer: a whole dot is
// either drawn or not, never cut by the surface it lies on).  The density on screen
// of the first q of the points is q x u_density / (s^2 cos) per internal pixel^2
// (s = internal pixels per model unit at the point's depth, cos = N.V), so the rank
// threshold is coverage x s^2 x cos / (u_density x dot area).
// Fragment stage: an antialiased disc of u_radius internal pixels, premultiplied.
//
// A minimum distance on screen (Secord's stipples never touch): the dots that pass are
// first written, with POINTS_CANDIDATES, to a grid of cells u_radius wide, the lowest
// rank of each cell kept (by depth); drawing, each dot looks at the cells around it and
// keeps its centre at least u_spacing x the sum of the two radii and u_gap from every dot of lower
// rank: it shrinks to fit (a dot of lower rank keeps its size), and is left out where it
// would shrink below 0.35 of its size or where a dot of lower rank holds its own cell.
// Of any two dots the one of higher rank gives way, so no two that are drawn touch, and
// a dot depends only on the points near it: they stay on the surface in a turntable.
// A dot gives way to the radius its neighbour is drawn at, not its full one: taken one by
// one in rank order, that is a chain; POINTS_RESOLVE rounds over the grid bound it from
// below (against full radii), above (against those bounds), below again, ..., and the
// dots are drawn at a lower bound, so that no two touch (fewer give way to dots that
// shrink or are left out themselves).
// The rule holds at every tone, with a least distance that follows the coverage
// (spacing_at): u_spacing x the sum of the radii and u_gap up to u_spacing_to.x, falling
// to 1 x the sum (still apart) by u_spacing_to.y (0.5); the gap fades by u_dark.y, and
// darker the factor falls below 1 (u_dark.x per unit of coverage): the dots overlap and
// merge into a dark mass.  The distance is the same in every direction on screen, so
// the merged dots form no rows: a prefix of the hierarchy on a slanted face is closer
// along the slant than across it on screen, and dots left to merge by their own
// distances alone merge along the slant first (the chains of dots that darker tones
// once made).  Past u_lift.x the candidates' density on a slanted face rises, by
// u_lift.y, from the face-on one on screen to the face-on one on the surface (denser
// on screen by 1 / N.V), so that the screen-space rule picks a subset that is as far
// apart across the slant as along it.
#include "common.glsl"

uniform float u_spacing;             // least centre distance over the sum of two dots' radii (0 = off)
uniform vec2 u_spacing_to;           // that factor falls to 1 from coverage .x to .y (the dots still apart)
uniform float u_gap;                 // and the least paper between two dots, internal pixels (up to .y)
uniform vec2 u_dark;                 // darker: (the factor's fall per unit coverage past .y, the coverage
                                     // by which the gap is gone)
uniform vec2 u_lift;                 // the candidates' density on slanted faces rises from coverage .x to .y
uniform float u_cell;                // the candidates' grid cell, internal pixels
uniform float u_radius;              // dot radius, internal pixels, in the light and middle tones
uniform float u_max_growth;          // the largest dot radius, as a factor on u_radius
uniform sampler2D u_candidates;      // the grid: (centre x, y, radius, rank); rank 2 = none
uniform sampler2D u_radii;           // per cell: (a bound on the radius its dot is drawn at, its coverage)

ivec2 grid_size() { return ivec2(ceil(u_resolution / u_cell)); }

// the least centre distance over the sum of two dots' radii at coverage c
float spacing_at(float c) {
    float a = clamp((c - u_spacing_to.x) / (u_spacing_to.y - u_spacing_to.x), 0.0, 1.0);
    return mix(u_spacing, 1.0, a) - u_dark.x * max(c - u_dark.y, 0.0);
}

// and the least paper between them, internal pixels
float gap_at(float c) { return u_gap * (1.0 - smoothstep(u_spacing_to.y, u_dark.y, c)); }

// The radius a dot at c of this rank and full radius keeps (0: left out) at coverage
// cover, against the dots of lower rank near it drawn at most at the radii of u_radii.
// It does not grow as those bounds grow: with upper bounds it is a lower bound of the
// radius the dots would keep taken one by one in rank order, and the other way round.
float kept_radius(vec2 c, float rank, float full, float cover) {
    if (u_spacing <= 0.0) return full;
    float k = spacing_at(cover);
    float gap = gap_at(cover);
    ivec2 g = grid_size();
    ivec2 cell = ivec2(floor(c / u_cell));
    float r = full;
    // neighbours of up to u_max_growth x u_radius
    int reach = int(ceil((k * (full + u_max_growth * u_radius) + gap) / u_cell));
    for (int j = -reach; j <= reach; ++j) {
        for (int i = -reach; i <= reach; ++i) {
            ivec2 q = cell + ivec2(i, j);
            if (any(lessThan(q, ivec2(0))) || any(greaterThanEqual(q, g))) continue;
            vec4 o = texelFetch(u_candidates, q, 0);
            if (o.w >= rank) continue;
            float other = texelFetch(u_radii, q, 0).x;
            r = min(r, (length(o.xy - c) - gap) / k - other);
        }
    }
    return r < 0.35 * full ? 0.0 : r;
}

#if defined POINTS_RESOLVE
// one round over the grid: each cell's dot's kept radius against the bounds of the
// round before (the first round's are the full radii)
#include "fullscreen_vs.glsl"
#if defined FRAGMENT_SHADER
out vec4 o_color;
void main() {
    ivec2 p = pixel();
    vec4 a = texelFetch(u_candidates, p, 0);
    vec4 b = texelFetch(u_radii, p, 0);
    o_color = a.w < 2.0 ? vec4(kept_radius(a.xy, a.w, a.z, b.y), b.y, 0.0, 0.0) : vec4(0.0);
}
#endif

#else  // the dots and their candidates

#if defined VERTEX_SHADER
in vec3 in_position;
in float in_rank;
uniform sampler2D gbuffer_light;     // z = N.V
uniform sampler2D gbuffer_color;     // the shaded colour (albedo x light): the reference's tone
uniform sampler2D u_zbuffer;         // window depth
uniform float u_density;             // points of the whole set per model unit^2
uniform float u_dot_ink;             // the most coverage any tone gets
uniform float u_separate;            // nominal coverage up to which dots keep their size and stay apart
uniform float u_dense;               // the densest candidates, as nominal coverage at u_radius (face-on)
uniform float u_edges;               // gain of the local contrast (edge) term on the tone
uniform float u_exposure;
uniform float u_gray_threshold;
uniform vec4 u_ink;
flat out vec2 v_center;
flat out float v_radius;
#if defined POINTS_CANDIDATES
flat out vec4 v_cand;
flat out float v_cover;
#endif
// the share of the plane that discs of a blue-noise set cover at nominal coverage x
// (density x disc area) is 1 - exp(-x - OVERLAP x^2) (measured on the hierarchy's sets;
// tests/test_stipple_dots.py); its inverse gives the nominal coverage of a tone
const float OVERLAP = 0.8;

void cull() {
    gl_Position = vec4(2.0, 2.0, 2.0, 1.0); gl_PointSize = 1.0; v_radius = 0.0;
#if defined POINTS_CANDIDATES
    v_cand = vec4(0.0); v_cover = 0.0;
#endif
}

float nominal(float c) {
    float l = -log(max(1.0 - c, 1e-4));
    return (sqrt(1.0 + 4.0 * OVERLAP * l) - 1.0) / (2.0 * OVERLAP);
}

const float SPACING_BOOST = 1.4;

float tone_at(ivec2 p) { return dot(texelFetch(gbuffer_color, p, 0).rgb, LUMA) * u_exposure; }

// The dot of this point, before the minimum distance: false where it is not drawn;
// else its centre (internal pixels), radius and the ink coverage its tone asks for.
bool dot_of(out vec2 center, out float radius, out float cover) {
    center = vec2(0.0); radius = 0.0; cover = 0.0;
    vec4 view = u_view * (u_model * vec4(in_position, 1.0));
    vec4 clip = u_proj * view;
    vec3 ndc = clip.xyz / clip.w;
    center = (ndc.xy * 0.5 + 0.5) * u_resolution;
    ivec2 p = ivec2(floor(center));
    ivec2 size = ivec2(u_resolution);
    if (clip.w <= 0.0 || any(lessThan(p, ivec2(0))) || any(greaterThanEqual(p, size))) return false;
    // beyond the share the densest candidates take here, before the tone is looked up (the
    // rank threshold below is at most this: dens <= u_dense, the slant's factor <= 1)
    float s = 0.5 * u_resolution.y * u_proj[1][1] / (u_ortho > 0.5 ? 1.0 : -view.z);
    float per_dens = s * s / (u_density * 3.14159265 * u_radius * u_radius);
    if (in_rank >= u_dense * per_dens) return false;
    float zc = texelFetch(u_zbuffer, p, 0).x;
    if (zc >= 1.0) return false;
    // the surface's depth slope around p: a point on it is within ~0.7 px of p's centre
    float slope = 0.0;
    ivec2 nb[4] = ivec2[4](ivec2(1, 0), ivec2(-1, 0), ivec2(0, 1), ivec2(0, -1));
    for (int i = 0; i < 4; ++i) {
        float z = texelFetch(u_zbuffer, clamp(p + nb[i], ivec2(0), size - 1), 0).x;
        if (z < 1.0) slope = max(slope, abs(z - zc));
    }
    float wz = ndc.z * 0.5 + 0.5;
    if (wz > zc + slope + 1e-5) return false;
    float lum = clamp(tone_at(p), 0.0, 1.0);
    // features: the tone's local contrast against a ring a few dots wide, on the surface
    // only (Secord's importance, which keeps edges: the dark side of an edge darker,
    // the light side lighter, the mean tone of a region unchanged)
    float ring = 0.0, nring = 0.0;
    float rr = 3.0 * u_radius;
    for (int i = 0; i < 8; ++i) {
        float a = 0.7853982 * float(i);
        ivec2 q = clamp(p + ivec2(round(rr * vec2(cos(a), sin(a)))), ivec2(0), size - 1);
        if (texelFetch(u_zbuffer, q, 0).x < 1.0) { ring += clamp(tone_at(q), 0.0, 1.0); nring += 1.0; }
    }
    if (nring > 0.0) lum = clamp(lum + u_edges * (lum - ring / nring), 0.0, 1.0);
    if (lum >= u_gray_threshold) return false;
    // the ink covers 1 - luminance of the shaded reference: dots of one size, apart,
    // up to u_separate; beyond, at that density, dots that grow until they merge
    // (coverage over the ink's own darkness: a dark grey ink covers more)
    cover = min((1.0 - lum) / max(1.0 - dot(u_ink.rgb, LUMA), 0.05), u_dot_ink);
    // (the dots that give way or shrink to keep their distance cover less, more so the
    // darker: the others grow to make up for it, up to 2.4x the nominal coverage at 0.45,
    // measured on the hierarchy's sets: tests/test_stipple_dots.py)
    float held = smoothstep(0.2, 0.45, cover);
    float x = nominal(cover) * (1.0 + SPACING_BOOST * held);
    // on a slanted surface the points come closer across the slant (their spacing there
    // is the face-on one x N.V): the density is capped lower so that they stay as far apart
    float cosv = max(abs(texelFetch(gbuffer_light, p, 0).z), 0.02);
    // (dens: the nominal coverage of the dots at u_radius; g: their growth); the dots grow
    // up to u_max_growth x their size (blobs along the rims otherwise): beyond, more of them,
    // up to u_dense
    float g = min(sqrt(x / min(x, u_separate * cosv)), u_max_growth);
    float dens = min(x / (g * g), u_dense);
    float r = u_radius * g;
    // (darker, the candidates' density on the surface rises to the face-on one: denser on
    // screen across the slant, for the screen-space rule to pick from)
    float q = dens * per_dens * pow(cosv, 1.0 - smoothstep(u_lift.x, u_lift.y, cover));
    if (in_rank >= q) return false;
    radius = r;
    return true;
}

#if defined POINTS_CANDIDATES
// a candidate into its cell of the grid: the lowest rank wins (the depth test)
void main() {
    vec2 c; float r, cover;
    if (!dot_of(c, r, cover)) { cull(); return; }
    vec2 g = vec2(grid_size());
    vec2 cell = floor(c / u_cell) + 0.5;
    v_center = c;
    v_radius = r;
    v_cand = vec4(c, r, in_rank);
    v_cover = cover;
    gl_Position = vec4(cell / g * 2.0 - 1.0, in_rank * 2.0 - 1.0, 1.0);
    gl_PointSize = 1.0;
}
#else
void main() {
    vec2 c; float r, cover;
    if (!dot_of(c, r, cover)) { cull(); return; }
    if (u_spacing > 0.0) {
        ivec2 g = grid_size();
        ivec2 cell = ivec2(floor(c / u_cell));
        // another candidate of lower rank holds this cell (closer than any spacing allows)
        if (texelFetch(u_candidates, clamp(cell, ivec2(0), g - 1), 0).w != in_rank) { cull(); return; }
        r = kept_radius(c, in_rank, r, cover);
        if (r <= 0.0) { cull(); return; }
    }
    v_center = c;
    v_radius = r;
    gl_Position = vec4(c / u_resolution * 2.0 - 1.0, 0.0, 1.0);
    gl_PointSize = 2.0 * r + 2.0;
}
#endif
#endif

#if defined FRAGMENT_SHADER && defined POINTS_CANDIDATES
flat in vec4 v_cand;
flat in float v_cover;
layout(location = 0) out vec4 o_color;
layout(location = 1) out vec4 o_radius;     // the first bound: the full radius
void main() { o_color = v_cand; o_radius = vec4(v_cand.z, v_cover, 0.0, 0.0); }
#elif defined FRAGMENT_SHADER
flat in vec2 v_center;
flat in float v_radius;
uniform vec4 u_ink;
out vec4 o_color;
void main() {
    float cov = clamp(v_radius + 0.5 - length(gl_FragCoord.xy - v_center), 0.0, 1.0);
    if (cov <= 0.0) discard;
    float a = cov * u_ink.a;
    o_color = vec4(u_ink.rgb * a, a);
}
#endif
#endif  // POINTS_RESOLVE
