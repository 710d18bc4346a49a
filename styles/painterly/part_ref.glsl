// The reference blurred over one part of the surface only (a joint-bilateral gather):
// the colour a stroke takes and the underpainting under the strokes, so neither mixes
// one part's paint into another's.  A mip level of the reference alone blurs across
// everything in its footprint -- a thin blue rod's colour over the grey cylinder beside
// it, a gear's over the case behind it.
//
// 5 x 5 taps, sigma apart, over +-2 sigma (sigma = 0.4 * 2^lod pixels, the blur of mip
// level `lod`), each from the level whose footprint is the spacing, with Gaussian
// weights; a tap counts only where the G-buffer there shows the same object and
// material (`ids0`), a normal within the crease angle of `n0` and a depth near the
// tangent plane at `c` -- a normalised convolution over the part's own surface.  Where
// a ring of 8 taps at 2 sigma is all on the part (most of a surface) a plain blur
// (pr_blur) is taken instead, and so where no tap counts.
//
// Needs, declared by the including shader: u_ref (premultiplied, mips), u_clip (view
// normal, depth), u_ids (unless ONE_ID), PR_SIZE (the canvas size, vec2), PR_REF_BIAS
// (mip levels u_ref is coarser than the canvas: 1 at half size; 0 if not defined),
// PR_COS_EDGE (float) and PR_PPU(depth) (canvas pixels per model unit at a depth).

#ifndef PR_REF_BIAS
#define PR_REF_BIAS 0.0
#endif
// u_ref's level for the blur of canvas level `lod` (a reference at half size: one fewer)
float pr_lod(float lod) { return max(lod - PR_REF_BIAS, 0.0); }

// whether the surface at c + off is the part at c (normal n0, depth d0, ids0)
bool pr_same(vec2 c, vec2 off, vec3 n0, float d0, vec2 ids0, float ppu) {
    vec2 q = c + off;
    if (any(lessThan(q, vec2(0.0))) || any(greaterThanEqual(q, PR_SIZE))) return false;
    ivec2 iq = ivec2(q);
    vec4 g = texelFetch(u_clip, iq, 0);
    if (g.w <= 0.0) return false;
#if !ONE_ID
    if (any(greaterThan(abs(texelFetch(u_ids, iq, 0).xy - ids0), vec2(0.5)))) return false;
#endif
    if (dot(normalize(g.xyz), n0) < PR_COS_EDGE) return false;
    float expect = d0 + dot(n0.xy, off) / (max(n0.z, 0.2) * ppu);
    return abs(g.w - expect) <= (0.5 * length(off) + 3.0) / ppu + 0.004 * d0;
}

// the reference at the blur of mip level `lod`, as a 3 x 3 binomial stencil of samples
// two levels finer: a mip level alone shifts its blur with the object's position on its
// texel grid (2^lod pixels), changing colours from frame to frame as the object turns
// (PR_MIP_BLUR: the mip level alone -- the underpainting, where it hardly shows)
vec4 pr_blur(vec2 c, float lod) {
#ifdef PR_MIP_BLUR
    vec4 m = textureLod(u_ref, c / PR_SIZE, pr_lod(lod));
    return m.a > 1e-3 ? vec4(m.rgb / m.a, 1.0) : vec4(0.0);
#endif
    float l = max(lod - 2.0, 0.0);
    float d = 0.57 * exp2(lod);
    vec4 acc = vec4(0.0);
    for (int j = -1; j <= 1; ++j)
        for (int i = -1; i <= 1; ++i)
            acc += float((2 - abs(i)) * (2 - abs(j))) * textureLod(u_ref, (c + vec2(float(i), float(j)) * d) / PR_SIZE, pr_lod(l));
    return acc.a > 1e-3 ? vec4(acc.rgb / acc.a, 1.0) : vec4(0.0);
}

vec4 part_ref(vec2 c, float lod, vec3 n0, float d0, vec2 ids0) {
    float sigma = 0.4 * exp2(lod);
    float ppu = PR_PPU(d0);
    // inside a part (the ring of taps at 2 sigma all on it) the mip level is the blur
    bool inside = true;
    for (int k = 0; k < 8 && inside; ++k) {
        float a = 0.78539816 * float(k);
        inside = pr_same(c, 2.0 * sigma * vec2(cos(a), sin(a)), n0, d0, ids0, ppu);
    }
    if (inside) return pr_blur(c, lod);
    float tap = max(lod - 1.32, 0.0);                  // footprint 2^tap = sigma
    vec4 acc = vec4(0.0);
    float wsum = 0.0;
    for (int j = -2; j <= 2; ++j) {
        for (int i = -2; i <= 2; ++i) {
            vec2 off = vec2(float(i), float(j)) * sigma;
            if (!pr_same(c, off, n0, d0, ids0, ppu)) continue;
            vec2 q = c + off;
            float w = exp(-0.5 * float(i * i + j * j));
            vec4 r = textureLod(u_ref, q / PR_SIZE, pr_lod(tap));
            if (r.a <= 1e-3) continue;
            acc += w * r / r.a;
            wsum += w;
        }
    }
    if (wsum <= 1e-4) return pr_blur(c, lod);
    return vec4(acc.rgb / wsum, 1.0);
}
