// Uniforms every pass may use; the pipeline sets whichever a program declares.
uniform vec2 u_resolution;       // size of the render targets in pixels (supersampled)
uniform float u_pixel_scale;     // internal pixels per pixel of a size setting (ssaa x height/1024,
                                 // or ssaa with render.pixel_sizes = "absolute")
uniform float u_ssaa;            // internal pixels per output pixel
uniform vec3 u_light_dir;        // unit vector towards the key light, view space
uniform float u_light_intensity;
uniform float u_ambient;
uniform vec4 u_background;       // straight RGBA; alpha 0 when transparent
uniform int u_seed;
uniform int u_frame;
uniform int u_turn;              // 1 when the camera is framed for a whole turn (turntables, batch
                                 // views, camera.fit = "turn"): a frame of a sequence
uniform float u_ortho;           // 1.0 for orthographic projection
uniform mat4 u_model;            // model -> render frame (up-axis fix)
uniform mat4 u_view;
uniform mat4 u_proj;
uniform mat4 u_inv_proj;
uniform float u_uv_density;      // model units per UV unit of the mesh (1 without UVs)

const vec3 LUMA = vec3(0.3, 0.59, 0.11);

float luminance(vec3 c) { return dot(c, LUMA); }

// Integer hash (seeded), uniform in [0, 1).
float hash12(uvec2 p, uint seed) {
    uint h = p.x * 1664525u + p.y * 1013904223u + seed * 2654435761u;
    h ^= h >> 16; h *= 2246822519u; h ^= h >> 13; h *= 3266489917u; h ^= h >> 16;
    return float(h) * (1.0 / 4294967296.0);
}

#if defined FRAGMENT_SHADER
ivec2 pixel() { return ivec2(gl_FragCoord.xy); }
#endif

vec4 fetch(sampler2D t, ivec2 p) {
    return texelFetch(t, clamp(p, ivec2(0), textureSize(t, 0) - 1), 0);
}
