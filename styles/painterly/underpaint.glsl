// The coherent painter's canvas before its strokes: on the object the reference
// blurred at the largest brush's scale (mixed with the paper by `underpaint`), so a
// gap between strokes shows a colour of the painting, not the paper; the paper
// elsewhere.  Premultiplied.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_normal;
uniform sampler2D u_ref;          // premultiplied reference with mips
uniform vec2 u_size;
uniform float u_gscale;           // G-buffer pixels per canvas pixel
uniform float u_lod;
uniform float u_underpaint;
uniform vec4 u_paper;             // rgb, a = 0 on a transparent background
out vec4 o_color;
void main() {
    vec4 g = fetch(gbuffer_normal, ivec2(gl_FragCoord.xy * u_gscale));
    vec4 r = textureLod(u_ref, gl_FragCoord.xy / u_size, u_lod);
    if (g.w <= 0.0 || r.a <= 1e-3) { o_color = vec4(u_paper.rgb * u_paper.a, u_paper.a); return; }
    vec3 c = mix(u_paper.rgb, r.rgb / r.a, u_underpaint);
    o_color = vec4(c, 1.0);
}
#endif
