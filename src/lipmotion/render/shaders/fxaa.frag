#version 330
// FXAA (Lottes' "console" variant): luma from four diagonal bilinear taps finds
// the edge direction, then two or four taps along the edge blend the stair
// steps away. Runs on the sRGB-encoded image, as intended.
uniform sampler2D u_image;
uniform vec2 u_texel;
in vec2 v_uv;
out vec4 f_color;
const vec3 LUMA = vec3(0.299, 0.587, 0.114);
void main() {
    vec2 uv = v_uv;
    vec3 rgbM = textureLod(u_image, uv, 0.0).rgb;
    float lNW = dot(textureLod(u_image, uv + vec2(-0.5, -0.5) * u_texel, 0.0).rgb, LUMA);
    float lNE = dot(textureLod(u_image, uv + vec2(0.5, -0.5) * u_texel, 0.0).rgb, LUMA);
    float lSW = dot(textureLod(u_image, uv + vec2(-0.5, 0.5) * u_texel, 0.0).rgb, LUMA);
    float lSE = dot(textureLod(u_image, uv + vec2(0.5, 0.5) * u_texel, 0.0).rgb, LUMA);
    float lM = dot(rgbM, LUMA);
    float lMin = min(lM, min(min(lNW, lNE), min(lSW, lSE)));
    float lMax = max(lM, max(max(lNW, lNE), max(lSW, lSE)));
    if (lMax - lMin < max(0.0312, lMax * 0.125)) {
        f_color = vec4(rgbM, 1.0);
        return;
    }
    vec2 dir = vec2(-((lNW + lNE) - (lSW + lSE)), (lNW + lSW) - (lNE + lSE));
    float reduce = max((lNW + lNE + lSW + lSE) * (0.25 / 8.0), 1.0 / 128.0);
    float rcp = 1.0 / (min(abs(dir.x), abs(dir.y)) + reduce);
    dir = clamp(dir * rcp, -8.0, 8.0) * u_texel;
    vec3 a = 0.5 * (textureLod(u_image, uv + dir * (1.0 / 3.0 - 0.5), 0.0).rgb
                  + textureLod(u_image, uv + dir * (2.0 / 3.0 - 0.5), 0.0).rgb);
    vec3 b = a * 0.5 + 0.25 * (textureLod(u_image, uv - dir * 0.5, 0.0).rgb
                             + textureLod(u_image, uv + dir * 0.5, 0.0).rgb);
    float lB = dot(b, LUMA);
    f_color = vec4((lB < lMin || lB > lMax) ? a : b, 1.0);
}
