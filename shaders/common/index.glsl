// Flat invocation index for 1-D work spread over a 2-D grid of workgroups (Sequence::dispatch_items folds
// dispatches wider than maxComputeWorkGroupCount[0] into y).
// Include it after the shader's `layout(local_size_x_id = ...) in;`: glslang folds gl_WorkGroupSize to its
// value at the point of use, and before that declaration the value is (1,1,1).
#ifndef FLOW4D_INDEX_GLSL
#define FLOW4D_INDEX_GLSL
uint flat_index() {
  return gl_GlobalInvocationID.x + gl_GlobalInvocationID.y * (gl_NumWorkGroups.x * gl_WorkGroupSize.x);
}
#endif
