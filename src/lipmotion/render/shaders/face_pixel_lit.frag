#version 330
in vec3 v_pos;
in vec3 v_normal;
in vec4 v_color;
in float v_gloss;
out vec4 f_color;

#include "lighting.glsl"

void main() {
    vec3 V = normalize(-v_pos);
    float len = length(v_normal);
    vec3 N = len > 1e-20 ? v_normal / len : V;
    vec3 albedo = v_color.rgb;
    float gloss = v_gloss;
    if (!gl_FrontFacing) {
        N = -N;
        albedo *= BACK_TINT;
        gloss = 0.0;
    }
    f_color = vec4(shade(N, V, albedo, v_color.a, gloss), 1.0);
}
