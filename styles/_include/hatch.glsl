// The `hatch` pass kind (nprcli/passes/hatch.py): ink strokes along the level sets of
// two stripe phases per corner (strokes along the smoothed principal direction, and
// crossing strokes along the other), drawn over the surface it rasterises again.
//
// A family's lines: phase = 0 mod 2 pi / 2^j, nested (the lines of j are among those
// of j + 1).  Per fragment the tone gives the ink coverage c; lines of constant width
// w (internal pixels) cover c when there are n = c x period / w of them per phase
// period on screen (period = 2 pi / |screen gradient of the phase|): all the lines of
// level J = floor(log2 n) are drawn, and of the next level's new lines (half-way
// between) the share n / 2^J - 1, where an object-space noise is below it -- so tone
// comes from how many strokes there are, every stroke is ink, and the set changes
// continuously with tone, distance and slant.  Lines are never closer than three
// stroke widths (see family): a darker tone widens them.  The second family starts where c passes
// u_cross_from, and the two then share the darkness.
#include "phase_stream.glsl"

#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_light;   // y = lit intensity
uniform float u_width;             // stroke width, internal pixels
uniform float u_period;            // model units between the lines of level 0
uniform float u_max_darkness;
uniform float u_cross_from;
uniform float u_exposure;
uniform float u_gray_threshold;
uniform vec4 u_ink;
out vec4 o_color;

float line(float d_px, float w) { return clamp(0.5 * w + 0.5 - d_px, 0.0, 1.0); }

// Ink of one family of lines for coverage c; g = the phase's screen gradient
// (radians per pixel), t = the strokes' direction in object space.  There are never
// more lines per period than MIN_GAP stroke widths each allow: then a whole level's
// lines are at least that far apart and the next level's, half-way between, half of it
// -- never closer than three widths (closer, they alias into stripes and a flecked grey;
// the width is at least one output pixel, so that is 3 pixels or more).  The gap scales
// with the width and so with the image: a floor in pixels spaced a small image's lines
// wider than a large one's at the same tone and widened its strokes to make up the
// tone (bars at 360-512 px).  Past the coverage that gives, the strokes widen, so dark
// tones come from wider strokes and the second family, not packing -- but never wider
// than the face allows: room = the face's width on screen (pixels), and a stroke is at
// most 1 / ROOM_STROKES of it (a narrow strip's strokes across it stay lines, not bars,
// and one along it does not fill it), though never under the base width.  There the
// lines come closer to hold the tone, a whole level down to NARROW_GAP base widths apart
// (the next level's half-way lines two); past that the strip is lighter.
const float MIN_GAP = 6.0;
const float ROOM_STROKES = 5.0;
const float NARROW_GAP = 4.0;
float family(float phi, float g, vec3 t, float c, float salt, float room) {
    if (c <= 0.0) return 0.0;
    float w_max = max(room / ROOM_STROKES, u_width);
    float gap = max(min(MIN_GAP * u_width, w_max / c), NARROW_GAP * u_width);
    float n_max = (TAU / g) / gap;                                     // lines per period at the most
    float n = min(c * (TAU / g) / u_width, n_max);
    float w = clamp(c * (TAU / g) / max(n, 1e-6), u_width, w_max);     // the width that gives c
    float per = TAU, frac_new = n, ink = 0.0, off = 0.0;
    if (n >= 1.0) {
        float J = floor(log2(n));
        per = TAU / exp2(J);
        frac_new = n / exp2(J) - 1.0;
        ink = line(dist_to(phi, per) / g, w);
        off = 0.5 * per;
    }
    // the partial level: lines half-way between, where the noise lets them through
    float spacing = u_period * per / TAU;                        // their spacing, model units
    // pieces of about 1.5 spacings across and 9 along the strokes (the stretch along t
    // is sign-free, so it is continuous wherever the strokes are)
    vec3 q = v_obj / (1.5 * spacing);
    q -= t * dot(q, t) * (1.0 - 1.0 / 6.0);
    float k = vnoise(q + salt);
    float vis = step(k, frac_new);
    return max(ink, vis * line(dist_to(phi - off, per) / g, w));
}

float room_px(vec2 d, vec3 px, vec3 py) {
    vec2 u = d / max(length(d), 1e-12);
    float m = max(length(px * u.x + py * u.y), length(py * u.x - px * u.y));   // model units per pixel
    return v_room / max(m, 1e-12);
}

void main() {
    // derivatives first, in uniform control flow
    vec2 d1 = vec2(dFdx(v_phase.x), dFdy(v_phase.x)), d2 = vec2(dFdx(v_phase.y), dFdy(v_phase.y));
    vec3 px = dFdx(v_obj), py = dFdy(v_obj);
    float g1 = max(length(d1), 1e-6), g2 = max(length(d2), 1e-6);
    vec3 t1 = stroke_dir(d1, px, py), t2 = stroke_dir(d2, px, py);
    // the face's width in pixels for each family: at the scale of the more foreshortened
    // of its two directions on screen (along its strokes and across them)
    float room1 = room_px(d1, px, py), room2 = room_px(d2, px, py);
    float lit = clamp(fetch(gbuffer_light, pixel()).y * u_exposure, 0.0, 1.0);
    if (lit >= u_gray_threshold) discard;
    float c = u_max_darkness * (u_gray_threshold - lit) / max(u_gray_threshold, 1e-3);
    // one family up to cross_from; beyond, the crossing family, the two sharing the
    // darkness (their union is c): dark tones from two layers of wider strokes
    float c1 = c <= u_cross_from ? c : max(u_cross_from, 1.0 - sqrt(1.0 - c));
    float c2 = c <= u_cross_from ? 0.0 : 1.0 - (1.0 - c) / max(1.0 - c1, 1e-3);
    float a = family(v_phase.x, g1, t1, c1, 0.0, room1);
    float b = family(v_phase.y, g2, t2, c2, 17.0, room2);
    float ink = 1.0 - (1.0 - a) * (1.0 - b);
    if (ink <= 0.0) discard;
    float al = ink * u_ink.a;
    o_color = vec4(u_ink.rgb * al, al);
}
#endif
