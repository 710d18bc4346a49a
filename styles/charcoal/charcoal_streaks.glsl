// Charcoal's streaks along the form: the `phases` pass kind (nprcli/passes/hatch.py)
// rasterises the mesh with the hatch field's stripe phases; this writes, per visible
// fragment, a value s uniform in (0, 1) that the charcoal pass (charcoal.glsl) drags
// the paper's tooth along.
//   lines along the field (level sets of the first phase), nested as hatching's are:
//   level J has 2^J lines per phase period, the level picked so that they are
//   u_stroke_width pixels apart on screen (the next level's lines come in by pieces of
//   the surface as the view comes closer: the streaks keep their size on screen and stay
//   on the surface); u = the distance to the nearest line over half the spacing is
//   uniform across the streaks, and the triangle wave of fract(u + h), h a noise
//   stretched along them, stays uniform and continuous while it breaks the streaks into
//   lengths.
// The coarsest level is the field's own period (six mean edge lengths): streaks never
// coarser than the mesh's features, on the small parts of an assembly too.
#include "phase_stream.glsl"

#if defined FRAGMENT_SHADER
uniform float u_period;         // model units per 2 pi of phase at level 0
uniform float u_stroke_width;   // streak spacing, pixels at a 1024-px height
uniform float u_field_scale;    // internal pixels per pixel of this target (it is at the output size)
out vec4 o_color;

void main() {
    vec2 d1 = vec2(dFdx(v_phase.x), dFdy(v_phase.x));
    vec3 px = dFdx(v_obj), py = dFdy(v_obj);
    float g = max(length(d1), 1e-6);                       // radians of phase per pixel here
    vec3 t = stroke_dir(d1, px, py);                       // the streaks' direction, object space
    // (at least 3 internal pixels apart: finer, they would alias)
    float want = max(u_stroke_width * u_pixel_scale, 3.0) / u_field_scale;
    // (a line of the level every 2 x want: s has two streaks per line spacing)
    float jf = log2(TAU / (g * 2.0 * want));
    float j = max(floor(jf), 0.0);
    float fr = jf >= 0.0 ? jf - j : 0.0;
    float spacing = u_period / exp2(j);                    // model units between the lines of level j
    // one noise, stretched along the streaks, both picks the pieces that take the next
    // level and breaks the streaks into lengths
    vec3 q = v_obj / (3.0 * spacing);
    q -= t * dot(q, t) * (1.0 - 1.0 / 5.0);
    float h = vnoise(q + 11.0);
    float lv = j + step(h, fr);
    float per = TAU / exp2(lv);
    float u = 2.0 * dist_to(v_phase.x, per) / per;
    // a triangle wave of a uniform value shifted round the circle: uniform, continuous
    // (no hard edge to alias), the same on both sides of a flip of the line field
    float w = fract(u + 2.0 * h);
    o_color = vec4(1.0 - abs(1.0 - 2.0 * w), 0.0, 0.0, 1.0);
}
#endif
