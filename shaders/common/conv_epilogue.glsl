// Shared by sparse_conv_body.glsl and sparse_conv_terms.comp: which output rows a dispatch writes, and
// what is added to a finished sum. The including shader declares, before including it, the specialization
// constants EPILOGUE and SLOPE, the buffers bias[] and live_counts[], and push fields n_out, row_base and
// live_index in `p`.
#ifndef FLOW4D_CONV_EPILOGUE_GLSL
#define FLOW4D_CONV_EPILOGUE_GLSL
// Output rows at or past live_counts[live_index] - row_base are padding, rows of a site set held at a
// guessed size, and are not visited. live_index 0xFFFFFFFF: every row is live (Live is bound, not read).
uint live_rows() {
  if (p.live_index == 0xFFFFFFFFu) return p.n_out;
  uint live = live_counts[p.live_index];
  return live > p.row_base ? min(p.n_out, live - p.row_base) : 0u;
}

// EPILOGUE 0: the raw sum; 1: + bias; 2: + bias, ReLU; 3: + bias, LeakyReLU(SLOPE).
vec4 finish(vec4 v, uint c4) {
  if (EPILOGUE >= 1u) v += bias[c4];
  if (EPILOGUE == 2u) v = max(v, vec4(0.0));
  if (EPILOGUE == 3u) v = mix(v, v * SLOPE, lessThan(v, vec4(0.0)));
  return v;
}
#endif
