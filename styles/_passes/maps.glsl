// Layers' maps (--layers): the G-buffer's depth, normal, N.V and ids in the files'
// conventions (nprcli/pipeline/layers.py), rows flipped so each read-back is already top
// row first and takes only the channels its file holds: the normal in OpenCV camera axes
// (y and z negated where the mesh is, 0 on the background), depth and ids as they are
// (the CPU scales depth to the file's units). Values are copied, not recomputed: the
// maps are the bits the G-buffer holds.
#include "common.glsl"
#if defined FRAGMENT_SHADER
uniform sampler2D u_depth;
uniform sampler2D u_normal;
uniform sampler2D u_ndotv;      // gbuffer.ndotv, or gbuffer.light (NDOTV_IN_LIGHT: its z)
layout(location = 0) out float o_depth;
layout(location = 1) out vec4 o_normal;
layout(location = 2) out float o_ndotv;
#ifdef IDS
uniform sampler2D u_ids;
layout(location = 3) out vec2 o_ids;
#endif
void main() {
    ivec2 size = textureSize(u_depth, 0);
    ivec2 p = ivec2(int(gl_FragCoord.x), size.y - 1 - int(gl_FragCoord.y));
    float d = texelFetch(u_depth, p, 0).r;
    vec4 n = texelFetch(u_normal, p, 0);
    o_depth = d;
    o_normal = d > 0.0 ? vec4(n.x, -n.y, -n.z, 0.0) : vec4(n.xyz, 0.0);
#ifdef NDOTV_IN_LIGHT
    o_ndotv = texelFetch(u_ndotv, p, 0).z;
#else
    o_ndotv = texelFetch(u_ndotv, p, 0).r;
#endif
#ifdef IDS
    o_ids = texelFetch(u_ids, p, 0).rg;
#endif
}
#endif
