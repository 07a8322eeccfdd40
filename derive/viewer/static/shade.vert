#version 300 es
// shh view: surfaces (indexed triangles, spheres = 0) or sphere impostors (an instanced cube around each
// receiver sphere and light, spheres = 1; shade.frag ray-casts the sphere inside it).
precision highp float;
layout(location = 0) in vec3 position;   // surfaces: the vertex; impostors: a corner of the cube [-1, 1]^3
layout(location = 1) in vec3 normal;
layout(location = 2) in vec3 center;     // impostors: the sphere
layout(location = 3) in float radius;
layout(location = 4) in vec3 radiance;   // lights: their radiance
layout(location = 5) in float material;  // receiver spheres: the materials row; lights: -1
uniform mat4 view_projection;
uniform int spheres;
out vec3 v_position;
out vec3 v_normal;
flat out vec3 v_center;
flat out float v_radius;
flat out vec3 v_radiance;
flat out int v_material;

void main() {
    v_position = spheres == 1 ? center + radius * position : position;
    v_normal = normal;
    v_center = center;
    v_radius = radius;
    v_radiance = radiance;
    v_material = int(material);
    gl_Position = view_projection * vec4(v_position, 1.0);
}
