#version 330
// The face, lit per vertex: front and back colours, interpolated by the rasteriser.
uniform mat4 u_view;
uniform mat4 u_proj;
in vec3 in_position;
in vec3 in_normal;
in vec4 in_color;  // linear albedo, ambient occlusion
in float in_gloss;
out vec3 v_front;
out vec3 v_back;

#include "lighting.glsl"

void main() {
    vec4 p = u_view * vec4(in_position, 1.0);
    float len = length(in_normal);
    vec3 V = normalize(-p.xyz);
    // the view is rigid: its rotation is the normal matrix
    vec3 N = len > 1e-20 ? mat3(u_view) * (in_normal / len) : V;
    v_front = shade(N, V, in_color.rgb, in_color.a, in_gloss);
    v_back = shade(-N, V, in_color.rgb * BACK_TINT, in_color.a, 0.0);
    gl_Position = u_proj * p;
}
