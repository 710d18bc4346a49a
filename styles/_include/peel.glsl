// The `lines` pass kind's second depth layer, for hidden lines by quantitative
// invisibility (Appel 1967): the nearest front-facing surface behind the visible one.
// A hidden line point farther than it has two or more front-facing surfaces in front
// of it (a part's back edges behind another part, the inner parts of an assembly
// behind their casing's wall) and is not drawn at hidden_layers = 1.  Front-facing by
// the smooth normal (windings of assemblies are not to be trusted); the visible layer
// is peeled off by its linear depth, with the pass's relative depth bias.  Writes the
// linear view depth (0 where there is none).
#include "common.glsl"

#if defined VERTEX_SHADER
in vec3 in_position;
in vec3 in_normal;
out vec3 v_view_pos;
out vec3 v_view_normal;
void main() {
    vec4 view = u_view * (u_model * vec4(in_position, 1.0));
    v_view_pos = view.xyz;
    v_view_normal = mat3(u_view) * (mat3(u_model) * in_normal);
    gl_Position = u_proj * view;
}
#endif

#if defined FRAGMENT_SHADER
in vec3 v_view_pos;
in vec3 v_view_normal;
uniform sampler2D u_zbuffer;     // the geometry pass's depth (window depth)
uniform float u_depth_bias;
out vec4 o_depth;

float linear_depth(float w) {
    float ndc = 2.0 * w - 1.0;
    float A = u_proj[2][2], B = u_proj[3][2];
    return u_ortho > 0.5 ? (B - ndc) / A : B / (ndc + A);
}

void main() {
    vec3 towards = u_ortho > 0.5 ? vec3(0.0, 0.0, 1.0) : normalize(-v_view_pos);
    if (dot(v_view_normal, towards) <= 0.0) discard;            // back-facing
    float z = -v_view_pos.z;
    float w = texelFetch(u_zbuffer, ivec2(gl_FragCoord.xy), 0).x;
    if (w < 1.0 && z <= linear_depth(w) * (1.0 + 4.0 * u_depth_bias) + 1e-6) discard;   // the visible layer
    o_depth = vec4(z, 0.0, 0.0, 1.0);
}
#endif
