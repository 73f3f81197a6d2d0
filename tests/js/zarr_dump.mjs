// Reads every level of an OME-Zarr image with zarrita (an independent Zarr v3 reader, sharding
// included) and writes each as raw little-endian bytes, C order, to <out>/<level>.bin, plus
// <out>/meta.json (the group's attributes and each level's shape and data type).
//   node tests/js/zarr_dump.mjs <store: directory or http(s) URL> <out directory>
import * as zarr from "zarrita";
import { FileSystemStore } from "@zarrita/storage";
import { closeSync, mkdirSync, openSync, writeFileSync, writeSync } from "node:fs";

const [source, out] = process.argv.slice(2);
if (!source || !out) {
  console.error("usage: node zarr_dump.mjs <store> <out>");
  process.exit(1);
}
const store = /^https?:/.test(source) ? new zarr.FetchStore(source) : new FileSystemStore(source);
const root = zarr.root(store);
const group = await zarr.open(root, { kind: "group" });
const ome = group.attrs.ome ?? { multiscales: group.attrs.multiscales };
mkdirSync(out, { recursive: true });
const levels = [];
for (const d of ome.multiscales[0].datasets) {
  const array = await zarr.open(root.resolve(d.path), { kind: "array" });
  const { data } = await zarr.get(array);
  // In pieces: one write of 2 GiB or more is more than node's fs allows.
  const bytes = new Uint8Array(data.buffer, data.byteOffset, data.byteLength);
  const fd = openSync(`${out}/${d.path}.bin`, "w");
  for (let at = 0; at < bytes.length; at += 1 << 28) writeSync(fd, bytes.subarray(at, Math.min(bytes.length, at + (1 << 28))));
  closeSync(fd);
  levels.push({ path: d.path, shape: array.shape, dtype: array.dtype });
}
writeFileSync(`${out}/meta.json`, JSON.stringify({ attributes: group.attrs, levels }, null, 1));
console.log(`zarr_dump: ${levels.length} levels of ${source}`);
