#version 330
// The face, lit per pixel: camera-space position, normal and material to the fragments.
uniform mat4 u_view;
uniform mat4 u_proj;
in vec3 in_position;
in vec3 in_normal;
in vec4 in_color;
in float in_gloss;
out vec3 v_pos;
out vec3 v_normal;
out vec4 v_color;
out float v_gloss;
void main() {
    vec4 p = u_view * vec4(in_position, 1.0);
    v_pos = p.xyz;
    v_normal = mat3(u_view) * in_normal;
    v_color = in_color;
    v_gloss = in_gloss;
    gl_Position = u_proj * p;
}
