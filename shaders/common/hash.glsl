// Open addressing with linear probing over a power-of-two table (docs/principles.md principle 3). The including
// shader declares buffers `table_keys` (uint) and `table_rows` (uint) before including this file.
#ifndef FLOW4D_HASH_GLSL
#define FLOW4D_HASH_GLSL
#include "keys.glsl"
#include "hash_key.glsl"

// Row stored for `key`, or -1. The table is never full (capacity >= 2N), so an empty slot ends every miss.
int hash_find(uint key, uint mask) {
  uint slot = hash_key(key) & mask;
  for (uint probe = 0; probe <= mask; ++probe) {
    uint k = table_keys[slot];
    if (k == key) return int(table_rows[slot]);
    if (k == NO_KEY) return -1;
    slot = (slot + 1) & mask;
  }
  return -1;
}
#endif
