// shh view: the main() of the shading program, pasted after the emitted GLSL ES value kernels and grid
// lookup (generated/glsl/es); SHADE_L is the lookup's shh_grid_shade_<L>. A pixel is shaded as
// derive/scene/render/render.py shades it: the first hit, the normal turned towards the camera, the
// reflected view direction, zero outside the grid's box, tone mapped (exposure, clamp, gamma 2.2).
uniform mat4 view_projection;
uniform vec3 eye;
uniform vec3 box_lo;
uniform vec3 box_hi;
uniform float exposure;
uniform int material;   // surfaces: the receiver's materials row
uniform int spheres;    // 1: sphere impostors
uniform vec2 viewport;  // pixels
uniform vec3 ray_forward, ray_right, ray_up;   // the pixel rays of render.camera_rays: forward + x right + y up
in vec3 v_position;
in vec3 v_normal;
flat in vec3 v_center;
flat in float v_radius;
flat in vec3 v_radiance;
flat in int v_material;
out vec4 color;

vec3 display(vec3 radiance) {
    return pow(clamp(radiance * exposure, 0.0, 1.0), vec3(1.0 / 2.2));
}

void main() {
    vec3 p = v_position;
    vec3 view = normalize(p - eye);
    vec3 n = normalize(v_normal);
    int row = material;
    if (spheres == 1) {
        // the ray through this pixel's centre, from the camera (not from the cube's interpolated
        // surface point, which the rasteriser's snapping of vertices moves by a fraction of a pixel)
        vec2 ndc = 2.0 * gl_FragCoord.xy / viewport - 1.0;
        view = normalize(ray_forward + ndc.x * ray_right + ndc.y * ray_up);
        // the ray eye + t view against the sphere: the nearer root ahead of the eye (receivers.ray_sphere_distance).
        // In float, b^2 - c cancels near the silhouette; r^2 - |oc - b view|^2 does not, and the second
        // root comes from the product of the roots (Haines et al., Ray Tracing Gems, ch. 7).
        vec3 oc = eye - v_center;
        float b = dot(oc, view);
        vec3 closest = oc - b * view;
        float disc = v_radius * v_radius - dot(closest, closest);
        if (disc < 0.0) discard;
        float c = dot(oc, oc) - v_radius * v_radius;
        float root = sqrt(disc);
        float near = -b - root;
        float far = -b + root;
        if (b < 0.0) near = c / far; else far = c / near;
        float t = near > 0.0 ? near : far;
        if (t <= 0.0) discard;
        p = eye + t * view;
        vec4 clip = view_projection * vec4(p, 1.0);
        gl_FragDepth = clamp(0.5 * clip.z / clip.w + 0.5, 0.0, 1.0);
        if (v_material < 0) {
            color = vec4(display(v_radiance), 1.0);
            return;
        }
        n = (p - v_center) / v_radius;
        row = v_material;
    } else {
        gl_FragDepth = gl_FragCoord.z;
    }
    if (dot(view, n) > 0.0) n = -n;
    vec3 reflected = normalize(view + 2.0 * (-dot(view, n)) * n);
    vec3 radiance = vec3(0.0);
    if (all(greaterThanEqual(p, box_lo)) && all(lessThanEqual(p, box_hi))) radiance = SHADE_L(p, n, reflected, row);
    color = vec4(display(radiance), 1.0);
}
