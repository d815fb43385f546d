// The slot hash of the device hash tables (hash.glsl, kmap_down_insert.comp); the CPU executor's builder
// (host_ref/kernel_map_fast.cpp) uses the same function.
#ifndef FLOW4D_HASH_KEY_GLSL
#define FLOW4D_HASH_KEY_GLSL
uint hash_key(uint k) {  // MurmurHash3 fmix32
  k ^= k >> 16;
  k *= 0x85ebca6bu;
  k ^= k >> 13;
  k *= 0xc2b2ae35u;
  k ^= k >> 16;
  return k;
}
#endif
