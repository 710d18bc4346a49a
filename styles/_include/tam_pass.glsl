// The shared fragment pass of `hatching` and `stipple` (only their TAMs differ).
#include "common.glsl"
#include "tam.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_light;     // y = lit intensity
uniform sampler2D gbuffer_uv;
uniform sampler2D gbuffer_position;
uniform sampler2D gbuffer_objnormal;
uniform float u_density;             // TAM tiles per model unit (triplanar)
uniform float u_uv_scale;            // factor on the density along the mesh's UVs
uniform float u_gray_threshold;
uniform float u_exposure;
uniform float u_tri_sharp;
uniform float u_tones;
#if !defined TAM_USE_UV
uniform bool u_use_uv;
#define TAM_USE_UV u_use_uv
#endif
uniform vec4 u_ink;
uniform vec4 u_paper;
// The TAM's colour at pixel p (transparent off the object).  With TAM_INK, ink or paper: the blended
// TAM value (grey where a tone, a mip level or a projection fades in) is thresholded at
// about one half, the threshold varied over the surface so that strokes fading in
// appear piece by piece; edges keep one internal pixel of antialiasing.  It takes
// derivatives (fwidth): a pass's compute twin (NPR_COMPUTE) goes without it, so one that
// calls it keeps its fragments and one that does not (hatching's paper) runs as compute.
#if !defined NPR_COMPUTE
vec4 tam_shade(ivec2 p) {
    vec4 g = fetch(gbuffer_light, p);
    vec4 pos = fetch(gbuffer_position, p);
    float intensity = clamp(g.y * u_exposure, 0.0, 1.0);
    vec3 w02, w35;
    tam_weights(intensity, u_tones, w02, w35);
    float v;
    if (TAM_USE_UV && has_mesh_uv(gbuffer_uv, p)) {
        vec2 uv, dx, dy;
        // the same tiles per model unit as the triplanar case, whatever the UV atlas' scale
        uv_setup(gbuffer_uv, p, u_density * u_uv_density * u_uv_scale, uv, dx, dy);
        // strokes keep their width on screen: the explicit mip levels do that; a texel is
        // a size pixel (scaled with the image), never less than an output pixel
        float k = max(u_pixel_scale, u_ssaa);
        v = tam_value_grad(uv, dx * k, dy * k, w02, w35);
    } else {
        Tri t = triplanar_setup(gbuffer_position, gbuffer_objnormal, p, u_density, u_tri_sharp);
        float k = max(u_pixel_scale, u_ssaa);
        for (int i = 0; i < 3; ++i) { t.dx[i] *= k; t.dy[i] *= k; }
        v = tam_value_tri(t, w02, w35);
    }
    if (v > u_gray_threshold) v = 1.0;
    float ink = 1.0 - clamp(v, 0.0, 1.0);
#if defined TAM_INK
    float theta = 0.5 + 0.4 * (vnoise(pos.xyz * u_density * 8.0) - 0.5);
    ink = clamp((ink - theta) / max(0.7 * fwidth(ink), 0.02) + 0.5, 0.0, 1.0);
#endif
    if (pos.w < 0.5) return vec4(0.0);
    return vec4(mix(u_paper.rgb, u_ink.rgb, ink), 1.0);
}
#endif
#if !defined TAM_OWN_MAIN
out vec4 o_color;
void main() { o_color = tam_shade(pixel()); }
#endif
#endif
