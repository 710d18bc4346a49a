// The mesh drawn with its two stripe phases per corner (the phase stream of
// nprcli/passes/hatch.py): the vertex stage both the `hatch` pass (hatch.glsl) and the
// `phases` pass (charcoal's streaks, charcoal_streaks.glsl) draw with, and what their
// fragment stages share: the phases and the object-space position, interpolated, the
// width of the face there (model units, in_position.w: nprcli.passes.hatch.face_room),
// the distance to the nearest line of a level, and a family's stroke direction.
#include "common.glsl"
#include "surface.glsl"

#if defined VERTEX_SHADER
in vec4 in_position;     // xyz, and w: the face's width
in vec2 in_phase;
out vec2 v_phase;
out vec3 v_obj;
out float v_room;
void main() {
    v_phase = in_phase;
    v_obj = in_position.xyz;
    v_room = in_position.w;
    gl_Position = u_proj * (u_view * (u_model * vec4(in_position.xyz, 1.0)));
}
#endif

#if defined FRAGMENT_SHADER
in vec2 v_phase;
in vec3 v_obj;
in float v_room;

const float TAU = 6.28318531;

// the distance (radians of phase) from phi to the nearest line of a level whose lines
// are per apart
float dist_to(float phi, float per) { return abs(phi - per * floor(phi / per + 0.5)); }

// a family's strokes run across its phase gradient d (its screen derivatives): along
// (-dy, dx) on screen, this in object space (px, py: the position's screen derivatives)
vec3 stroke_dir(vec2 d, vec3 px, vec3 py) { return normalize(-px * d.y + py * d.x + 1e-12); }
#endif
