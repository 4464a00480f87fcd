#version 430 core
// The source image carried by the mesh, cross-dissolved into the target image, optionally tinted
// by the triangle's rotation-angle colour. Textures hold premultiplied RGBA with image row 0
// (the top of the picture) first, so a UV with v up (OBJ's convention) samples at (u, 1 - v);
// the output is premultiplied too, blended ONE, ONE_MINUS_SRC_ALPHA over the background.

layout(std430, binding = 0) readonly buffer Angles { float angle[]; };  // a_T, one per triangle
layout(std430, binding = 1) readonly buffer Table { vec4 table[]; };    // colormap entries, sRGB

uniform sampler2D source_image;
uniform sampler2D target_image;
uniform float weight;        // the target's share: colour = (1 - weight) src + weight dst
uniform float tint;          // how much of the rotation-angle colour is mixed in, 0..1
uniform float t;
uniform int cyclic;          // as in fill_fragment.glsl
uniform vec2 value_range;

in vec2 uv0;
in vec2 uv1;
out vec4 color;

#include "colormap_lookup.glsl"

void main() {
    // weight is the same for the whole draw, so both samples stay in uniform control flow
    // (their mip levels come from screen-space derivatives).
    vec4 c = vec4(0.0);
    if (weight < 1.0) {
        c += (1.0 - weight) * texture(source_image, vec2(uv0.x, 1.0 - uv0.y));
    }
    if (weight > 0.0) {
        c += weight * texture(target_image, vec2(uv1.x, 1.0 - uv1.y));
    }
    if (tint > 0.0) {
        c.rgb = mix(c.rgb, lookup(t * angle[gl_PrimitiveID]) * c.a, tint);
    }
    color = c;
}
