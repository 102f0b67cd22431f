// Lighting in camera space (x right, y up, z toward the viewer), linear RGB in,
// sRGB out. Included by both shading modes: evaluated per vertex (interpolated
// in the rasteriser, cheap: llvmpipe's cost is in the fragments) or per pixel.
// The uniforms are set from lipmotion.render.materials.Lighting.

// the inside of an open surface (seen through the mouth or eye holes): a dark cavity
#define BACK_TINT vec3(0.12, 0.045, 0.045)

uniform vec3 u_key_dir;
uniform vec3 u_key_col;
uniform vec3 u_fill_dir;
uniform vec3 u_fill_col;
uniform vec3 u_rim_dir;
uniform vec3 u_rim_col;
uniform vec3 u_sky;
uniform vec3 u_ground;
uniform vec3 u_wrap;
uniform float u_spec;
uniform float u_exposure;

vec3 encode_srgb(vec3 c) {
    c *= u_exposure;
    // soft shoulder above 0.8 (C1), so highlights roll off instead of clipping
    c = min(c, 0.8 + 0.2 * (1.0 - 1.0 / (1.0 + 5.0 * max(c - 0.8, 0.0))));
    c = clamp(c, 0.0, 1.0);
    return mix(c * 12.92, 1.055 * pow(c, vec3(1.0 / 2.4)) - 0.055, step(0.0031308, c));
}

// N, V unit vectors; albedo linear RGB; ao ambient occlusion (1 open, 0 enclosed);
// gloss 0 (matte) .. 1 (wet: eyes): 0.25 is plain skin, higher is stronger and sharper
vec3 shade(vec3 N, vec3 V, vec3 albedo, float ao, float gloss) {
    // wrap diffuse: light reaches further past the terminator in red (skin scattering)
    vec3 iw = 1.0 / (1.0 + u_wrap);
    float nk = dot(N, u_key_dir);
    // no shadow maps: occlusion darkens the key a little and the soft lights fully
    vec3 diffuse = u_key_col * clamp((nk + u_wrap) * iw, 0.0, 1.0) * (0.45 + 0.55 * ao)
                 + u_fill_col * clamp((dot(N, u_fill_dir) + u_wrap) * iw, 0.0, 1.0) * ao;
    vec3 ambient = mix(u_ground, u_sky, 0.5 + 0.5 * N.y) * ao;
    float m = 1.0 - max(dot(N, V), 0.0);
    float rim = m * m * m * clamp(dot(N, u_rim_dir) + 0.6, 0.0, 1.0);
    vec3 H = normalize(u_key_dir + V);
    float nh = max(dot(N, H), 0.0);
    float s = nh * nh; s *= s; s *= s; s *= s; s *= s;  // Blinn-Phong, exponent 32
    float wet = clamp(gloss * 2.0 - 0.5, 0.0, 1.0);
    float s4 = s * s; s4 *= s4;
    s = mix(s, 3.0 * s4, wet);  // wet surfaces: exponent 128, a small bright highlight
    float fresnel = 0.25 + 0.75 * m * m;
    // a cornea (gloss 1: the eyes, whose normals are its dome's) mirrors the key light too:
    // a small near-white catchlight, exponent 128
    float mirror = clamp(gloss * 10.0 - 9.0, 0.0, 1.0) * s4;
    vec3 c = albedo * (ambient + diffuse) + u_rim_col * (rim * ao) * (0.3 + albedo)
           + u_key_col * ((u_spec * 4.0 * gloss * fresnel * s + u_spec * 10.0 * mirror)
                          * ao * clamp(nk * 4.0, 0.0, 1.0));
    return encode_srgb(c);
}
