#version 430 core
// Vertex positions arrive relative to the view centre (the float64 shift happens on the host or
// in a Warp kernel), so float32 keeps its precision however far the mesh sits from the origin.

in vec2 position;
uniform vec2 scale;  // (2 / view width, 2 / view height): world units to clip space

void main() {
    gl_Position = vec4(position * scale, 0.0, 1.0);
}
