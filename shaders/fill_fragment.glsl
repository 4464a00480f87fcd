#version 430 core
// Flat colour per triangle from its current rotation angle t * a_T through a colormap table.
// Per-triangle data is read by gl_PrimitiveID, so vertices are never duplicated.

layout(std430, binding = 0) readonly buffer Angles { float angle[]; };  // a_T, one per triangle
layout(std430, binding = 1) readonly buffer Table { vec4 table[]; };    // colormap entries, sRGB

uniform float t;
uniform int cyclic;          // 1: the table spans one period of 2*pi; 0: it spans value_range
uniform vec2 value_range;    // (lo, hi) for a sequential table
uniform int highlight;       // 1: back-facing (flipped) triangles get highlight_color
uniform vec4 highlight_color;

out vec4 color;

#include "colormap_lookup.glsl"

void main() {
    // The renderer draws the frame mirrored (world y down the rows) with clockwise as the front
    // face, so the source's counter-clockwise triangles are front faces: a back face is a
    // triangle whose signed area is negative in this frame.
    if (highlight != 0 && !gl_FrontFacing) {
        color = highlight_color;
        return;
    }
    color = vec4(lookup(t * angle[gl_PrimitiveID]), 1.0);
}
