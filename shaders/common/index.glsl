// Flat invocation index for 1-D work spread over a 2-D grid of workgroups (Sequence::dispatch_items folds
// dispatches wider than maxComputeWorkGroupCount[0] into y).
#ifndef FLOW4D_INDEX_GLSL
#define FLOW4D_INDEX_GLSL
uint flat_index() {
  return gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * (gl_NumWorkGroups.x * gl_WorkGroupSize.x);
}
#endif
