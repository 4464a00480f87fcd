#version 430 core
// Mesh edges drawn over the fill; the colour is premultiplied by its alpha.

uniform vec4 line_color;

out vec4 color;

void main() {
    color = line_color;
}
