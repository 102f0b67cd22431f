#version 330
in vec3 v_front;
in vec3 v_back;
out vec4 f_color;
void main() {
    f_color = vec4(gl_FrontFacing ? v_front : v_back, 1.0);
}
