// Real-time hatching with tonal art maps (Praun, Hoppe, Webb, Finkelstein 2001),
// as the tutorial lays it out: 6 tones packed in the R, G, B channels of two
// mip-mapped textures (levels built explicitly, strokes of constant texel width);
// per-pixel intensity -> 6 blend weights (the tutorial's two 1D weight textures,
// computed here in closed form: a tent of width 1 around the continuous tone
// index, so two neighbouring tones blend); the weighted sum of the TAM samples is
// the ink; a grey threshold turns light grey to white.
#include "surface.glsl"

const float TAM_LEVELS = 4.0;   // the generator's explicit mip levels (tam_texture's default)
uniform sampler2D u_tam_a;   // tones 0,1,2 (intensity: 1 = paper)
uniform sampler2D u_tam_b;   // tones 3,4,5

// Blend weights of tones 0-2 and 3-5 for lit intensity `intensity` (0..1).
void tam_weights(float intensity, float tones, out vec3 w02, out vec3 w35) {
    float t = clamp(1.0 - intensity, 0.0, 1.0) * (tones - 1.0);
    w02 = max(vec3(0.0), 1.0 - abs(vec3(t) - vec3(0.0, 1.0, 2.0)));
    w35 = max(vec3(0.0), 1.0 - abs(vec3(t) - vec3(3.0, 4.0, 5.0)));
}

// The mip level from the footprint's extent in v -- across the strokes, which run along
// u -- but at most two levels finer than the isotropic choice (the larger extent): on a
// slanted face strokes keep their width instead of blurring into a coarse level, and
// along them (where sampling is sparse) only their ends can alias.  Every level has
// the tone's mean ink, so the tone does not depend on the level.  Chosen here, not by
// the GL's anisotropic filtering, whose level choice differs between drivers (llvmpipe
// thins strokes to a third of their width on a face seen square-on).
float tam_value_grad(vec2 uv, vec2 dx, vec2 dy, vec3 w02, vec3 w35) {
    vec2 ext = max(abs(dx), abs(dy)) * vec2(textureSize(u_tam_a, 0));
    // (and never past the TAM's own levels: below them are box averages, grey)
    float lod = min(log2(max(max(ext.y, 0.25 * ext.x), 1e-6)), TAM_LEVELS - 1.0);
    vec3 a = textureLod(u_tam_a, uv, lod).rgb;
    vec3 b = textureLod(u_tam_b, uv, lod).rgb;
    return dot(w02, a) + dot(w35, b);
}

float tam_value_tri(Tri t, vec3 w02, vec3 w35) {
    float acc = 0.0;
    for (int i = 0; i < 3; ++i)
        if (t.w[i] > 0.001) acc += t.w[i] * tam_value_grad(t.uv[i], t.dx[i], t.dy[i], w02, w35);
    return acc;
}
