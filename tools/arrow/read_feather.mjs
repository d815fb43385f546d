// Reads Feather v2 files back with the Apache Arrow JavaScript library and prints, per file, its columns
// in order with their Arrow types and values (half-precision columns also as raw bit patterns), as JSON:
//   node read_feather.mjs FILE.feather...
// Used by the tests to check what `flow4d submit` wrote with the same library that wrote it.
import { readFileSync } from 'node:fs';
import { tableFromIPC } from 'apache-arrow';

const out = {};
for (const path of process.argv.slice(2)) {
  const table = tableFromIPC(readFileSync(path));
  out[path] = table.schema.fields.map((field) => {
    const column = table.getChild(field.name);
    const entry = { name: field.name, type: String(field.type), rows: column.length };
    entry.values = Array.from({ length: column.length }, (_, i) => column.get(i));
    // Float16 columns hold their bit patterns (toArray gives them); get() widens each to a number.
    if (String(field.type) === 'Float16') entry.bits = Array.from(column.toArray());
    return entry;
  });
}
process.stdout.write(JSON.stringify(out));
