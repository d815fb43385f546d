// Linear site keys (docs/principles.md principle 3): key = ((x * Y + y) * Z + z) * T + t.
#ifndef FLOW4D_KEYS_GLSL
#define FLOW4D_KEYS_GLSL
const uint NO_KEY = 0xFFFFFFFFu;  // empty hash slot, dropped point; never a site (grids are checked)

uint key_of(ivec4 c, uvec4 g) {
  return ((uint(c.x) * g.y + uint(c.y)) * g.z + uint(c.z)) * g.w + uint(c.w);
}
ivec4 coord_of(uint key, uvec4 g) {
  ivec4 c;
  c.w = int(key % g.w); key /= g.w;
  c.z = int(key % g.z); key /= g.z;
  c.y = int(key % g.y);
  c.x = int(key / g.y);
  return c;
}
bool in_grid(ivec4 c, uvec4 g) {
  return all(greaterThanEqual(c, ivec4(0))) && all(lessThan(uvec4(c), g));
}
#endif
