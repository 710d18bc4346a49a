// Dither screens after Veryovka & Buchanan 1999, as the tutorial shows them: a
// threshold texture at output resolution (one screen cell = `scale` output
// pixels, nearest lookup, tiled); the pixel is ink where the intensity is below
// the threshold.  Tiles of the noise screens are shifted and mirrored per tile by
// a seeded hash, so the screen never visibly repeats.  In object space the cell
// position comes from a planar projection of the model-space position (the axis
// facing the normal most), scaled so a cell is `scale` pixels at the model's
// centre distance: the screen sticks to the surface.  `auto` is object space for
// the frames of a turn (u_turn) and screen space otherwise.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D gbuffer_light;
uniform sampler2D gbuffer_color;
uniform sampler2D gbuffer_position;
uniform sampler2D gbuffer_objnormal;
uniform sampler2D u_screen_tex;
uniform int u_space;
uniform float u_scale;
uniform float u_gamma;
uniform vec4 u_ink;
uniform vec4 u_paper;
uniform int u_screen_kind;    // 0 ordered matrix, 1 noise (decorrelate tiles), 2 image
out vec4 o_color;

float threshold_at(vec2 cell) {
    ivec2 size = textureSize(u_screen_tex, 0);
    ivec2 c = ivec2(floor(cell));
    ivec2 tile = ivec2(floor(vec2(c) / vec2(size)));
    ivec2 q = c - tile * size;
    if (u_screen_kind == 1) {
        uint s = uint(u_seed);
        ivec2 shift = ivec2(hash12(uvec2(tile + 4096), s) * float(size.x),
                            hash12(uvec2(tile + 8192), s + 1u) * float(size.y));
        if (hash12(uvec2(tile + 12288), s + 2u) > 0.5) q.x = size.x - 1 - q.x;
        if (hash12(uvec2(tile + 16384), s + 3u) > 0.5) q.y = size.y - 1 - q.y;
        q = (q + shift) % size;
    }
    return texelFetch(u_screen_tex, q, 0).r;
}

void main() {
    ivec2 p = pixel();
    vec4 pos = fetch(gbuffer_position, p);
    if (pos.w < 0.5) { o_color = vec4(0.0); return; }
#if PARAM_TONE == TONE_COLOR    // a compile-time constant: only the target it reads is rendered
    float I = luminance(fetch(gbuffer_color, p).rgb);
#else
    float I = fetch(gbuffer_light, p).y;
#endif
    I = pow(clamp(I, 0.0, 1.0), u_gamma);
    float cell_px = max(u_scale * u_pixel_scale, u_ssaa);   // internal pixels per screen cell (>= 1 output px)
    vec2 cell;
    bool object_space = u_space == SPACE_OBJECT || (u_space == SPACE_AUTO && u_turn == 1);
    if (object_space) {
        vec3 n = abs(fetch(gbuffer_objnormal, p).xyz);
        float dist = length(u_view[3].xyz);             // camera distance to the model centre
        float px_per_unit = u_proj[1][1] * 0.5 * u_resolution.y / (u_ortho > 0.5 ? 1.0 : dist);
        vec2 plane = (n.x >= n.y && n.x >= n.z) ? pos.zy : (n.y >= n.z ? pos.xz : pos.xy);
        cell = plane * px_per_unit / cell_px;
    } else {
        cell = gl_FragCoord.xy / cell_px;
    }
    float th = threshold_at(cell);
    float ink = I < th ? 1.0 : 0.0;
    o_color = vec4(mix(u_paper.rgb, u_ink.rgb, ink), 1.0);
}
#endif
