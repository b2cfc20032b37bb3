// Reference for bench_sph_demons: meshoptimizer's simplifier on the bench's QEM mesh.
// usage: node bench/ref_meshopt.mjs MESH.bin TARGET_FACES [RUNS]
//   MESH.bin: uint32 nv, uint32 nt, float32 xyz[nv], uint32 tri[nt] (little endian)
// The package path comes from $MESHOPT_JS (default /tmp/mo/node_modules/meshoptimizer/index.js).
import { readFileSync } from 'node:fs';
import { pathToFileURL } from 'node:url';

const [file, targetFaces, runsArg] = process.argv.slice(2);
const js = process.env.MESHOPT_JS || '/tmp/mo/node_modules/meshoptimizer/index.js';
const { MeshoptSimplifier } = await import(pathToFileURL(js).href);
await MeshoptSimplifier.ready;
const buf = readFileSync(file);
const nv = buf.readUInt32LE(0), nt = buf.readUInt32LE(4);
const pos = new Float32Array(buf.buffer.slice(buf.byteOffset + 8, buf.byteOffset + 8 + 12 * nv));
const idx = new Uint32Array(buf.buffer.slice(buf.byteOffset + 8 + 12 * nv, buf.byteOffset + 8 + 12 * nv + 12 * nt));
const runs = Number(runsArg || 5);
const times = [], cpu = [];
let out = null, err = 0;
for (let r = 0; r < runs + 1; r++) {          // one warm-up run (wasm compilation, JIT)
  const t0 = process.hrtime.bigint(), c0 = process.cpuUsage();
  [out, err] = MeshoptSimplifier.simplify(idx, pos, 3, 3 * Number(targetFaces), 1e9, []);
  const t1 = process.hrtime.bigint(), c1 = process.cpuUsage(c0);
  if (r > 0) { times.push(Number(t1 - t0) / 1e6); cpu.push((c1.user + c1.system) / 1e3); }
}
times.sort((a, b) => a - b); cpu.sort((a, b) => a - b);
const mid = Math.floor(times.length / 2);
// first field: median CPU ms of the process (the bench compares CPU times), then wall
console.log(`meshopt_ms ${cpu[mid].toFixed(3)} wall_ms ${times[mid].toFixed(3)} faces ${out.length / 3} error ${err.toExponential(3)}`);
