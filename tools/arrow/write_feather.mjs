// Writes Argoverse 2 scene flow submission files (Feather v2 = the Arrow IPC file format) with the Apache
// Arrow project's JavaScript library, for `flow4d submit`:
//   node write_feather.mjs MANIFEST.json
// The manifest lists {"out", "rows", "version", "data"} per sweep; `data` is a raw little-endian file of
// rows * 3 uint16 half-precision bit patterns (x, y, z per row), then, for leaderboard version 1, rows
// bytes of is_dynamic (0/1). flow4d rounds to half precision itself (IEEE round to nearest even) because
// apache-arrow's own float -> Float16 conversion mis-rounds values just below a power of two.
import { readFileSync, writeFileSync } from 'node:fs';
import { Bool, Float16, Table, makeData, makeVector, tableToIPC, vectorFromArray } from 'apache-arrow';

function half_column(bits, rows, axis) {
  const values = new Uint16Array(rows);
  for (let i = 0; i < rows; ++i) values[i] = bits[3 * i + axis];
  return makeVector(makeData({ type: new Float16(), length: rows, nullCount: 0, data: values }));
}

function bool_column(bytes) {
  return vectorFromArray(Array.from(bytes, (b) => b !== 0), new Bool());
}

function sweep_table(entry) {
  const raw = readFileSync(entry.data);
  const rows = entry.rows;
  const flow_bytes = rows * 3 * 2;
  const expected = flow_bytes + (entry.version === 1 ? rows : 0);
  if (raw.length !== expected) throw new Error(`${entry.data}: ${raw.length} bytes, expected ${expected}`);
  const bits = new Uint16Array(raw.buffer.slice(raw.byteOffset, raw.byteOffset + flow_bytes));
  const flow = {
    flow_tx_m: half_column(bits, rows, 0),
    flow_ty_m: half_column(bits, rows, 1),
    flow_tz_m: half_column(bits, rows, 2),
  };
  if (entry.version === 1)
    return new Table({ ...flow, is_dynamic: bool_column(raw.subarray(flow_bytes, flow_bytes + rows)) });
  if (entry.version === 2) return new Table({ is_valid: bool_column(new Uint8Array(rows).fill(1)), ...flow });
  throw new Error(`leaderboard version ${entry.version}: 1 or 2`);
}

try {
  const manifest = JSON.parse(readFileSync(process.argv[2], 'utf8'));
  for (const entry of manifest.files) writeFileSync(entry.out, tableToIPC(sweep_table(entry), 'file'));
} catch (e) {
  process.stderr.write(`write_feather: ${e.message}\n`);
  process.exit(1);
}
