#version 330
// MSAA resolve by hand: on llvmpipe this is ~2.5x faster than glBlitFramebuffer
uniform sampler2DMS u_image;
uniform int u_samples;
out vec4 f_color;
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    vec3 c = vec3(0.0);
    for (int i = 0; i < u_samples; i++) c += texelFetch(u_image, p, i).rgb;
    f_color = vec4(c / float(u_samples), 1.0);
}
