// The geometry pass: rasterises the mesh once per frame into the G-buffer
// targets that the frame's passes read.  The pipeline defines OUT_<TARGET> as the
// colour attachment location of each target it needs; the others compile away.
#include "common.glsl"

#if defined VERTEX_SHADER
in vec3 in_position;
in vec3 in_normal;
in vec2 in_uv;
in vec4 in_color;
in vec3 in_ids;

out vec3 v_view_pos;
out vec3 v_view_normal;
out vec3 v_obj_pos;
out vec3 v_obj_normal;
out vec2 v_uv;
out vec4 v_color;
flat out vec3 v_ids;

void main() {
    vec4 world = u_model * vec4(in_position, 1.0);
    vec4 view = u_view * world;
    v_view_pos = view.xyz;
    v_view_normal = mat3(u_view) * (mat3(u_model) * in_normal);
    v_obj_pos = in_position;
    v_obj_normal = in_normal;
    v_uv = in_uv;
    v_color = in_color;
    v_ids = in_ids;
    gl_Position = u_proj * view;
}
#endif

#if defined FRAGMENT_SHADER
in vec3 v_view_pos;
in vec3 v_view_normal;
in vec3 v_obj_pos;
in vec3 v_obj_normal;
in vec2 v_uv;
in vec4 v_color;
flat in vec3 v_ids;

uniform sampler2D u_albedo_tex;
uniform float u_has_texture;

#ifdef OUT_COLOR
layout(location = OUT_COLOR) out vec4 o_color;
#endif
#ifdef OUT_ALBEDO
layout(location = OUT_ALBEDO) out vec4 o_albedo;
#endif
#ifdef OUT_NORMAL
layout(location = OUT_NORMAL) out vec4 o_normal;
#endif
#ifdef OUT_DEPTH
layout(location = OUT_DEPTH) out vec4 o_depth;
#endif
#ifdef OUT_LIGHT
layout(location = OUT_LIGHT) out vec4 o_light;
#endif
#ifdef OUT_NDOTV
layout(location = OUT_NDOTV) out vec4 o_ndotv;
#endif
#ifdef OUT_IDS
layout(location = OUT_IDS) out vec4 o_ids;
#endif
#ifdef OUT_UV
layout(location = OUT_UV) out vec4 o_uv;
#endif
#ifdef OUT_POSITION
layout(location = OUT_POSITION) out vec4 o_position;
#endif
#ifdef OUT_OBJNORMAL
layout(location = OUT_OBJNORMAL) out vec4 o_objnormal;
#endif

void main() {
    vec3 n = normalize(v_view_normal);
    vec3 on = normalize(v_obj_normal);
    if (!gl_FrontFacing) { n = -n; on = -on; }   // two-sided: open meshes show their inside
    vec3 v = u_ortho > 0.5 ? vec3(0.0, 0.0, 1.0) : normalize(-v_view_pos);
    vec3 l = normalize(u_light_dir);
    float ndl = dot(n, l);
    float ndv = dot(n, v);
    float ndh = max(dot(n, normalize(l + v)), 0.0);
    float lit = clamp(u_ambient + (1.0 - u_ambient) * u_light_intensity * max(ndl, 0.0), 0.0, 1.0);
    vec4 albedo = v_color;
    if (u_has_texture > 0.5) albedo *= texture(u_albedo_tex, v_uv);
#ifdef OUT_COLOR
    o_color = vec4(albedo.rgb * lit, 1.0);
#endif
#ifdef OUT_ALBEDO
    o_albedo = vec4(albedo.rgb, 1.0);
#endif
#ifdef OUT_NORMAL
    o_normal = vec4(n, -v_view_pos.z);   // w: linear depth, so one fetch gives both
#endif
#ifdef OUT_DEPTH
    o_depth = vec4(-v_view_pos.z, 0.0, 0.0, 1.0);
#endif
#ifdef OUT_LIGHT
    o_light = vec4(ndl, lit, ndv, ndh);
#endif
#ifdef OUT_NDOTV
    o_ndotv = vec4(ndv, 0.0, 0.0, 1.0);
#endif
#ifdef OUT_IDS
    o_ids = vec4(v_ids.xy, 0.0, 1.0);
#endif
#ifdef OUT_UV
    o_uv = vec4(v_uv, v_ids.z, 1.0);
#endif
#ifdef OUT_POSITION
    o_position = vec4(v_obj_pos, 1.0);
#endif
#ifdef OUT_OBJNORMAL
    o_objnormal = vec4(on, 1.0);
#endif
}
#endif
