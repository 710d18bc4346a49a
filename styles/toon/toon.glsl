// Cartoon shading after Lake et al. 2000: the lit intensity indexes a 1D toon
// texture with nearest filtering (flat bands), the texel modulates the material
// colour.  Outlines are the pipeline's [outline] pass.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_light;    // y = lit intensity, w = N.H
uniform sampler2D gbuffer_albedo;
uniform sampler2D gbuffer_normal;   // z: the normal's, in view space
uniform sampler2D light_soft;       // r: the lit intensity blurred on the surface, g: the normal's z
                                    // there; half the output size, linear filtering (soften.glsl)
const float SAME_SURFACE = 0.05;    // the interpolated normal z this near the pixel's: its surface
uniform sampler2D u_ramp;           // bands x 1, nearest
uniform float u_highlight;
uniform float u_shininess;
out vec4 o_color;

void main() {
    ivec2 p = pixel();
    vec4 albedo = fetch(gbuffer_albedo, p);
    if (albedo.a == 0.0) { o_color = vec4(0.0); return; }
    vec4 g = fetch(gbuffer_light, p);
    vec2 s = texture(light_soft, (vec2(p) + 0.5) / u_resolution).rg;
    float soft = abs(s.y - fetch(gbuffer_normal, p).z) < SAME_SURFACE ? s.x : g.y;
    float tone = texture(u_ramp, vec2(clamp(soft, 0.0, 1.0), 0.5)).r;
    vec3 c = albedo.rgb * tone;
    if (u_highlight > 0.0 && g.x > 0.0 && pow(g.w, u_shininess) > 0.5)
        c = mix(c, vec3(1.0), u_highlight);
    o_color = vec4(c, 1.0);
}
#endif
