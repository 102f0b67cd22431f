#version 330
out vec4 f_color;
void main() {
    // the primitive number in RGB (24 bits), alpha 1 where the face is seen from behind
    int id = gl_PrimitiveID;
    f_color = vec4(float(id & 255), float((id >> 8) & 255), float((id >> 16) & 255),
                   gl_FrontFacing ? 0.0 : 255.0) / 255.0;
}
