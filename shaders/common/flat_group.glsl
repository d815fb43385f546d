// Flat workgroup index for dispatches whose group count was folded into y (Sequence::dispatch_groups).
#ifndef FLOW4D_FLAT_GROUP_GLSL
#define FLOW4D_FLAT_GROUP_GLSL
uint flat_group() { return gl_WorkGroupID.x + gl_WorkGroupID.y * gl_NumWorkGroups.x; }
#endif
