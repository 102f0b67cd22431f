#version 330
// FXAA's first pass: copies the image and marks the pixels FXAA must touch by
// writing depth 0 there (1 elsewhere). The second pass then runs the full FXAA
// shader under a depth test, so the early depth test skips flat pixels; a
// software rasteriser evaluates both sides of a branch, so this halves the cost.
// The contrast test is looser than FXAA's own, so every pixel it would change
// is marked; FXAA's own test still decides the rest.
uniform sampler2D u_image;
out vec4 f_color;
const vec3 LUMA = vec3(0.299, 0.587, 0.114);
void main() {
    ivec2 p = ivec2(gl_FragCoord.xy);
    ivec2 hi = textureSize(u_image, 0) - 1;
    vec3 m = texelFetch(u_image, p, 0).rgb;
    float lM = dot(m, LUMA);
    float lN = dot(texelFetch(u_image, ivec2(p.x, min(p.y + 1, hi.y)), 0).rgb, LUMA);
    float lS = dot(texelFetch(u_image, ivec2(p.x, max(p.y - 1, 0)), 0).rgb, LUMA);
    float lE = dot(texelFetch(u_image, ivec2(min(p.x + 1, hi.x), p.y), 0).rgb, LUMA);
    float lW = dot(texelFetch(u_image, ivec2(max(p.x - 1, 0), p.y), 0).rgb, LUMA);
    float lo = min(lM, min(min(lN, lS), min(lE, lW)));
    float top = max(lM, max(max(lN, lS), max(lE, lW)));
    f_color = vec4(m, 1.0);
    gl_FragDepth = (top - lo < 0.5 * max(0.0312, top * 0.125)) ? 1.0 : 0.0;
}
