#version 330
// depth only, for the ambient occlusion bake (lipmotion.render.materials.bake_occlusion)
uniform mat4 u_mvp;
in vec3 in_position;
void main() { gl_Position = u_mvp * vec4(in_position, 1.0); }
