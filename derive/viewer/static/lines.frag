#version 300 es
precision highp float;
in vec3 v_colour;
out vec4 color;

void main() {
    color = vec4(v_colour, 1.0);
}
