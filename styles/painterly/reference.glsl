// The reference the strokes paint, at the canvas size (or, for the coherent painter,
// which reads them only blurred, half of it per axis: u_step = 2), and the field they
// follow.
//
//   0: the reference, premultiplied by coverage (mip levels are built after this pass:
//      colour / coverage at a level is the reference blurred there, never mixed with
//      the background).  With the built-in reference ("paint") it is the material
//      colour with the key light's value, lifted by a fill light, warm where lit and
//      cool in shadow, darker and cooler in crevices (where the surface is concave: the
//      divergence of the blurred view normals, in model units), with a highlight; with
//      another style as the reference (NESTED), that style's rendering.
//   1: the field, premultiplied: x = n . l_f, the key light placed as at azimuth 0 and
//      fixed on the model (its isophotes are curves on the surface, the same in every
//      view: the strokes' direction); yzw = the material colour (where strokes of the
//      same surface stop: a texture's patches, fixed on the surface too).
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_albedo;
uniform sampler2D gbuffer_light;
uniform sampler2D u_clip;          // canvas size: view normal, depth
uniform sampler2D u_shape;         // canvas size, mips: (normal xy, depth, 1) x coverage
#ifdef NESTED
uniform sampler2D u_nested;        // the reference style's rendering (straight alpha), canvas size
#endif
uniform int u_factor;              // internal pixels per canvas pixel
uniform int u_step;                // canvas pixels per pixel of this pass's targets (1 or 2)
uniform vec3 u_field_light;        // n . u_field_light: the field (view space of this frame)
uniform float u_fill;              // lifts the shadows: value = fill + (1 - fill) * lit
uniform float u_warmth;            // warm light, cool shadow
uniform float u_crevice;           // darkening where the surface is concave
uniform float u_highlight;
uniform vec2 u_crevice_lod;        // the curvature's two scales (mip levels of u_shape)
uniform float u_ppu;               // canvas pixels per model unit at depth 1 (perspective) or anywhere (ortho)
layout(location = 0) out vec4 o_ref;
layout(location = 1) out vec4 o_field;

vec2 normal_at(vec2 uv, float lod) {
    vec4 s = textureLod(u_shape, uv, lod);
    return s.w > 1e-3 ? s.xy / s.w : vec2(0.0);
}

// divergence of the view normals at a mip level, per model unit: > 0 convex, < 0 concave
float curvature(vec2 uv, vec2 texel, float lod, float depth) {
    float h = exp2(lod);
    vec2 dx = vec2(h * texel.x, 0.0), dy = vec2(0.0, h * texel.y);
    float div = (normal_at(uv + dx, lod).x - normal_at(uv - dx, lod).x
                 + normal_at(uv + dy, lod).y - normal_at(uv - dy, lod).y) / (2.0 * h);
    float ppu = u_ortho > 0.5 ? u_ppu : u_ppu / max(depth, 1e-3);
    return div * ppu;
}

void main() {
    vec2 size = vec2(textureSize(u_clip, 0));
    // at u_step canvas pixels per pixel (2: half size): one canvas pixel of each block
    // sampled, the block's coverage
    ivec2 p = min(pixel() * u_step + u_step / 2, ivec2(size) - 1);
    vec2 uv = (vec2(pixel()) + 0.5) * float(u_step) / size;
    vec4 g = fetch(u_clip, p);
    float cover = textureLod(u_shape, uv, log2(float(u_step))).w;
    // off the object: left as cleared (0); a discard lets llvmpipe skip whole blocks
    if (g.w <= 0.0 && cover <= 0.0) discard;
    cover = max(cover, g.w > 0.0 ? 1.0 / float(u_factor * u_factor * u_step * u_step) : 0.0);
    ivec2 q = p * u_factor + u_factor / 2;
    vec3 albedo = fetch(gbuffer_albedo, q).rgb;
    vec3 n = g.w > 0.0 ? normalize(g.xyz) : vec3(0.0, 0.0, 1.0);
#ifdef NESTED
    vec4 nested = clamp(fetch(u_nested, p), 0.0, 1.0);
    o_ref = vec4(nested.rgb * nested.a, nested.a);
#else
    vec4 light = fetch(gbuffer_light, q);
    float ndl = light.x;
    float value = mix(u_fill, 1.0, light.y);
    float t = smoothstep(-0.35, 0.75, ndl);
    vec3 tint = mix(vec3(0.74, 0.83, 1.02), vec3(1.04, 0.96, 0.82), t);
    tint /= luminance(tint);
    vec3 col = albedo * value * mix(vec3(1.0), tint, u_warmth);
    float depth = g.w > 0.0 ? g.w : 1.0;
    vec2 texel = 1.0 / size;
    float k = 0.6 * curvature(uv, texel, u_crevice_lod.x, depth) + 0.4 * curvature(uv, texel, u_crevice_lod.y, depth);
    float cav = clamp(-k * 0.06, 0.0, 1.0) * u_crevice;
    col *= mix(vec3(1.0), vec3(0.55, 0.58, 0.70), clamp(cav, 0.0, 1.0));
    float spec = pow(max(light.w, 0.0), 28.0) * step(0.0, ndl) * u_highlight;
    col = col + spec * vec3(1.0, 0.97, 0.9) * (1.0 - col) * 1.5;
    col = clamp(col, 0.0, 1.0);
    o_ref = vec4(col * cover, cover);
#endif
    o_field = vec4(dot(n, u_field_light), albedo) * cover;
}
#endif
