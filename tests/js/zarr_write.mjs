// Writes a Zarr v3 array with zarrita (an independent writer) from raw little-endian C-order
// values, for sokudo's import tests:
//   node tests/js/zarr_write.mjs <values.raw> <out store> '<json: {shape, chunkShape, dtype, codecs}>'
// codecs is zarrita's codec metadata list after the bytes codec (e.g. [{"name":"zstd",...}]).
import * as zarr from "zarrita";
import { FileSystemStore } from "@zarrita/storage";
import { readFileSync } from "node:fs";

const [raw, out, specText] = process.argv.slice(2);
const spec = JSON.parse(specText);
const types = { uint8: Uint8Array, int8: Int8Array, uint16: Uint16Array, int16: Int16Array, uint32: Uint32Array,
  int32: Int32Array, float32: Float32Array, float64: Float64Array };
const bytes = readFileSync(raw);
const T = types[spec.dtype];
const data = new T(bytes.buffer.slice(bytes.byteOffset, bytes.byteOffset + bytes.byteLength));
const store = new FileSystemStore(out);
const array = await zarr.create(zarr.root(store), {
  shape: spec.shape, chunkShape: spec.chunkShape, dtype: spec.dtype, fillValue: 0,
  codecs: [{ name: "bytes", configuration: { endian: "little" } }, ...spec.codecs],
});
const stride = spec.shape.map((_, i) => spec.shape.slice(i + 1).reduce((a, b) => a * b, 1));
await zarr.set(array, null, { data, shape: spec.shape, stride });
console.log(`zarr_write: ${out} ${JSON.stringify(spec.shape)} ${spec.dtype}`);
