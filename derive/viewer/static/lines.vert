#version 300 es
// shh view: the grid's leaves as lines, coloured by depth.
precision highp float;
layout(location = 0) in vec3 position;
layout(location = 1) in vec3 colour;
uniform mat4 view_projection;
out vec3 v_colour;

void main() {
    v_colour = colour;
    gl_Position = view_projection * vec4(position, 1.0);
}
