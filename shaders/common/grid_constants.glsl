// A site grid as specialization constants 4-7, for shaders that decode keys (coord_of): a division by a
// constant compiles to a multiply, where lavapipe loops over lanes for a division by a pushed value (it
// has no vector integer division). Ids 0-3 stay the including shader's own.
#ifndef FLOW4D_GRID_CONSTANTS_GLSL
#define FLOW4D_GRID_CONSTANTS_GLSL
layout(constant_id = 4) const uint GX = 1;
layout(constant_id = 5) const uint GY = 1;
layout(constant_id = 6) const uint GZ = 1;
layout(constant_id = 7) const uint GW = 1;
const uvec4 GRID = uvec4(GX, GY, GZ, GW);
#endif
