#version 430 core
// A textured mesh: positions as in mesh_vertex.glsl (relative to the view centre), and each
// vertex's fixed (u, v) on the source image and on the target image (static buffers).

in vec2 position;
in vec2 source_uv;
in vec2 target_uv;
uniform vec2 scale;  // (2 / view width, 2 / view height): world units to clip space

out vec2 uv0;
out vec2 uv1;

void main() {
    gl_Position = vec4(position * scale, 0.0, 1.0);
    uv0 = source_uv;
    uv1 = target_uv;
}
