// Tone shading of Gooch et al. 1998:
//   k_cool = (0, 0, b) + alpha * k_d,  k_warm = (y, y, 0) + beta * k_d,
//   colour = mix(k_cool, k_warm, (1 + N.L) / 2)  (+ a white highlight),
// with k_d the material colour; edges come from the [outline] pass.
// balance > 0: the blend's N.L is taken against the light less that share of its
// component towards the viewer (renormalised): a key light from the camera's side lights
// nearly everything seen, and the cool tone would only reach the rims; turned side-on,
// the warm-to-cool split runs across the middle of the object, as the paper places it.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_light;    // x = N.L, w = N.H
uniform sampler2D gbuffer_albedo;
uniform sampler2D gbuffer_normal;   // view-space normal, w = linear depth
uniform float u_balance;
uniform float u_b;
uniform float u_y;
uniform float u_alpha;
uniform float u_beta;
uniform float u_highlight;
uniform float u_shininess;
uniform bool u_use_material;
out vec4 o_color;
void main() {
    ivec2 p = pixel();
    vec4 albedo = fetch(gbuffer_albedo, p);
    if (albedo.a == 0.0) { o_color = vec4(0.0); return; }
    vec4 g = fetch(gbuffer_light, p);
    vec3 kd = u_use_material ? albedo.rgb : vec3(0.75);
    vec3 cool = vec3(0.0, 0.0, u_b) + u_alpha * kd;
    vec3 warm = vec3(u_y, u_y, 0.0) + u_beta * kd;
    float ndl = g.x;
    if (u_balance > 0.0) {
        vec4 nd = fetch(gbuffer_normal, p);
        vec4 h = u_inv_proj * vec4((vec2(p) + 0.5) / u_resolution * 2.0 - 1.0, 0.0, 1.0);
        vec3 v = u_ortho > 0.5 ? vec3(0.0, 0.0, 1.0) : normalize(-h.xyz / h.w);
        vec3 l = normalize(u_light_dir);
        vec3 side = l - u_balance * dot(l, v) * v;
        // a light straight from the viewer has no side: then from above
        side = length(side) > 1e-3 ? normalize(side) : vec3(0.0, 1.0, 0.0);
        ndl = dot(normalize(nd.xyz), side);
    }
    float t = (1.0 + clamp(ndl, -1.0, 1.0)) * 0.5;
    vec3 c = mix(cool, warm, t);
    if (g.x > 0.0) c += u_highlight * pow(max(g.w, 0.0), u_shininess);
    o_color = vec4(clamp(c, 0.0, 1.0), 1.0);
}
#endif
