// A part, not a stage: included by the fragment stages that colour by rotation angle, after
// their Table buffer and their cyclic and value_range uniforms (see gpumorph.shaders).
const float TWO_PI = 6.28318530717958647692;

// Piecewise-linear lookup between table entries; gpumorph/render/colormaps.py's
// colormap_colors() is its twin.
vec3 lookup(float value) {
    int n = table.length();
    if (cyclic != 0) {
        float x = value / TWO_PI * float(n);
        x -= float(n) * floor(x / float(n));
        int i = min(int(floor(x)), n - 1);
        float f = x - float(i);
        return mix(table[i].rgb, table[(i + 1) % n].rgb, f);
    }
    float span = value_range.y - value_range.x;
    float u = span > 0.0 ? clamp((value - value_range.x) / span, 0.0, 1.0) : 0.5;
    float x = u * float(n - 1);
    int i = min(int(floor(x)), n - 2);
    float f = x - float(i);
    return mix(table[i].rgb, table[i + 1].rgb, f);
}
